link:
  url: udpin:0.0.0.0:1²
mission_file: ../../../../mission/default.yaml
data_dir: /tmp/tigris-hostile-data
