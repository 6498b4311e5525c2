link:
  url: udpin:0.0.0.0:14550
mission_file: ../../../../mission/default.yaml
data_dir: /tmp/tigris-hostile-data
