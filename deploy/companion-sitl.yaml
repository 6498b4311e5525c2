# Settings for flying the JSBSim SITL on this machine:
#   mkdir -p runs && openssl rand -hex 32 > runs/feed.key && chmod 600 runs/feed.key   # once
#   tigris-companion sitl --mavlink udpin:127.0.0.1:14550 --observations udp:127.0.0.1:14600 \
#     --observations-key runs/feed.key --speedup 5
#   tigris-companion serve --config deploy/companion-sitl.yaml
link:
  url: udpout:127.0.0.1:14550     # the SITL listens (udpin) there; udpout hears only that address
  autopilot: ardupilot            # the SITL is ArduPlane-like
  link_timeout_s: 3.0

mission_file: ../mission/default.yaml
data_dir: ../runs                 # relative to this file: <repo>/runs/<run id>/

observations:
  url: udp:127.0.0.1:14600
  key_file: ../runs/feed.key      # the SITL camera tags its frames with the same key (--observations-key)
  camera_ids: [sitl-forward]
  allow_from: [127.0.0.1]

replanning:
  period_s: 30.0
  min_interval_s: 5.0
  planning_time_s: 2.0
  upload_time_s: 2.0

control:
  may_set_auto: true
  may_retake_control: false
  end_action: loiter

shutdown:
  graceful_timeout_s: 5.0
