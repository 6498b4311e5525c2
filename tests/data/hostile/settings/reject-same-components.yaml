link:
  url: udpin:0.0.0.0:14550
  own_component_id: 1
mission_file: ../../../../mission/default.yaml
data_dir: /tmp/tigris-hostile-data
