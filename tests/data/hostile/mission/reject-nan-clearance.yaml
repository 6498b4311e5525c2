# Missing hiker, Wharton State Forest (New Jersey Pine Barrens), on the Batona Trail.
# The hiker was last seen at the trail's crossing of the Batsto River road; a second
# sighting report puts them further north along the trail. Flat ground (about 20 m AMSL),
# so heights above the origin are heights above ground.
name: batona-trail-missing-hiker

origin:                      # launch point; the local ENU frame is centred here
  lat_deg: 39.7000
  lon_deg: -74.6000
  alt_amsl_m: 20.0

area:                        # search area, about 4 km x 4 km
  polygon_latlon_deg:
    - [39.6820, -74.6240]
    - [39.6800, -74.5770]
    - [39.7000, -74.5740]
    - [39.7180, -74.5800]
    - [39.7190, -74.6220]
    - [39.7000, -74.6270]

grid:
  cell_size_m: 50.0

prior:                       # the map's shape; expected_targets scales it so that its cells sum to one hiker
  expected_targets: 1        # (without it each value is read as that cell's own probability, the paper's form)
  background_probability: 0.02
  gaussians:
    - center_latlon_deg: [39.6930, -74.6080]   # last known point
      sigma_m: 450.0
      peak: 0.45
    - center_latlon_deg: [39.7110, -74.5930]   # unconfirmed sighting further along the trail
      sigma_m: 300.0
      peak: 0.30
  polygons:
    - polygon_latlon_deg:                       # river corridor: lost hikers follow water
        - [39.6850, -74.6020]
        - [39.6860, -74.5980]
        - [39.7050, -74.5900]
        - [39.7040, -74.5940]
      probability: 0.12

vehicle:
  airspeed_m_s: 20.0
  min_turn_radius_m: 100.0
  altitude_agl_m: {min_m: 100.0, max_m: 150.0}
  max_climb_angle_deg: 8.0
  budget_m: 8000.0
  start: {east_m: -1500.0, north_m: -1500.0, alt_agl_m: 120.0, heading_deg: 45.0}

camera:                      # forward-facing, tilted down; pitch measured from straight down
  hfov_deg: 36.9
  vfov_deg: 36.9
  pitch_from_nadir_deg: 65.0

sensor:                      # TPR(range): the paper's equation (1)
  model: logistic
  a: 1.1
  b_per_m: 0.01
  c_m: 610.0
  cutoff_m: 600.0
  false_positive: per_frame  # a detector: Poisson false alarms per frame (paper: FPR = 1 - TPR per cell)
  false_alarms_per_frame: 0.05

reward:
  positive_weight: 1.0       # R_p
  negative_weight: 1.0       # R_n

planner:
  extend_distance_m: 500.0
  near_radius_m: 1500.0
  prune_radius_m: 400.0
  planning_time_s: 5.0
  seed: 0

safety:
  min_clearance_m: .nan
