link:
  url: udpin:0.0.0.0:14550
mission_file: no-such-mission.yaml
data_dir: /tmp/tigris-hostile-data
