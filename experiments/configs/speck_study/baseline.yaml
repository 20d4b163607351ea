extends: base.yaml
model:
  name: speck
  options:
    resolution: quarter
