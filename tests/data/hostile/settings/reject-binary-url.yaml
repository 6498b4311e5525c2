link:
  url: !!binary aGVsbG8=
mission_file: ../../../../mission/default.yaml
data_dir: /tmp/tigris-hostile-data
