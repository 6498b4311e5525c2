# Overdue angler on the Mullica River (New Jersey Pine Barrens): the campaign's second prior shape.
# Where the default mission has one last known point and a sighting, here the belief is spread
# over several clue areas and a long river corridor: the car found at a landing, a dropped bag
# further upstream, a phone's last ping (a broad sector), and the river between them, which a lost
# angler follows. Flat ground (about 10 m AMSL), so heights above the origin are heights above ground.
name: mullica-river-overdue-angler

origin:                      # the landing where the car was found; the local ENU frame is centred here
  lat_deg: 39.6500
  lon_deg: -74.6500
  alt_amsl_m: 10.0

area:                        # search area, about 5 km x 3.2 km along the river
  polygon_en_m:
    - [-1400.0, -1500.0]
    - [3600.0, -1300.0]
    - [3800.0, 1500.0]
    - [1200.0, 1700.0]
    - [-1500.0, 1300.0]

grid:
  cell_size_m: 50.0

prior:                       # a shape, scaled so that its cells sum to one angler
  expected_targets: 1
  background_probability: 0.01
  gaussians:
    - center_en_m: [0.0, 0.0]          # the car at the landing
      sigma_m: 250.0
      peak: 0.30
    - center_en_m: [1900.0, 500.0]     # the bag found upstream
      sigma_m: 200.0
      peak: 0.35
    - center_en_m: [2900.0, -600.0]    # the phone's last ping: a broad sector
      sigma_m: 600.0
      peak: 0.12
  polygons:
    - polygon_en_m:                    # the river corridor, about 150 m wide, landing to upstream bend
        - [-1300.0, -250.0]
        - [400.0, 100.0]
        - [1900.0, 400.0]
        - [3500.0, 900.0]
        - [3550.0, 1050.0]
        - [1900.0, 560.0]
        - [400.0, 250.0]
        - [-1300.0, -100.0]
      probability: 0.15

vehicle:
  airspeed_m_s: 20.0
  min_turn_radius_m: 100.0
  altitude_agl_m: {min_m: 100.0, max_m: 150.0}
  max_climb_angle_deg: 8.0
  budget_m: 8000.0
  start: {east_m: -1200.0, north_m: 1000.0, alt_agl_m: 120.0, heading_deg: 135.0}

camera:                      # the default mission's camera and detector
  hfov_deg: 36.9
  vfov_deg: 36.9
  pitch_from_nadir_deg: 65.0

sensor:
  model: logistic
  a: 1.1
  b_per_m: 0.01
  c_m: 610.0
  cutoff_m: 600.0
  false_positive: per_frame
  false_alarms_per_frame: 0.05

reward:
  positive_weight: 1.0
  negative_weight: 1.0

planner:
  extend_distance_m: 500.0
  near_radius_m: 1500.0
  prune_radius_m: 400.0
  planning_time_s: 5.0
  seed: 0
