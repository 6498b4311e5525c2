# tigris-companion service settings for a companion computer behind mavlink-router
# (docs/service.md documents every key; docs/deployment.md the installation).
# Installed as /etc/tigris-companion/companion.yaml; relative paths are relative to this file.
link:
  url: udpin:127.0.0.1:14551      # mavlink-router's UdpEndpoint (Mode = Normal) sends here
  autopilot_system_id: 1
  autopilot_component_id: 1
  own_component_id: 191           # MAV_COMP_ID_ONBOARD_COMPUTER
  autopilot: auto                 # auto | ardupilot | px4 (auto: from the HEARTBEAT)
  link_timeout_s: 5.0
  telemetry_rate_hz: 10.0
  mission_timeouts: {default_s: 3.0, item_s: 0.5, retries: 8}   # a telemetry radio is slower than the spec assumes
  command_timeouts: {ack_s: 1.5, retries: 5, confirm_s: 5.0}
  upload_timeout_s: 120.0
  allow_from: [127.0.0.1]         # mavlink-router on this computer (docs/deployment.md, "Who the service hears")
  signing_key_file: /etc/tigris-companion/mavlink-signing.key   # the autopilot's MAVLink 2 signing key

mission_file: ../mission/default.yaml   # on the aircraft: /etc/tigris-companion/mission.yaml
data_dir: /var/lib/tigris-companion     # one run directory per flight

observations:
  url: udp:127.0.0.1:14600        # the onboard detector's frames (docs/observation-feed.md)
  max_pose_gap_s: 0.5
  min_score: 0.0
  pending_timeout_s: 3.0
  key_file: /etc/tigris-companion/feed.key   # the detector tags every frame (docs/observation-feed.md)
  camera_ids: [forward]           # the detector's camera_id
  allow_from: [127.0.0.1]         # the detector runs on this computer
  replay_window_s: 10.0

replanning:
  period_s: 60.0
  min_interval_s: 10.0
  on_detection: true
  entropy_drop_bits: 25.0
  planner: tigris                 # tigris | rig-tree | lawnmower
  planning_time_s: 3.0
  upload_time_s: 5.0
  reuse_tree: true

control:
  may_set_auto: true
  may_retake_control: false       # an operator's mode change is final until they select AUTO again
  end_action: loiter              # loiter | rtl

limits:
  max_items: 700
  altitude_agl_m: {min_m: 80.0, max_m: 150.0}
  area_margin_m: 150.0

shutdown:
  graceful_timeout_s: 10.0        # matches TimeoutStopSec in deploy/tigris-companion.service
