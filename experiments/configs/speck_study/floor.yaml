extends: base.yaml
model:
  name: speck
  options:
    resolution: quarter
    min_v: -1.0
