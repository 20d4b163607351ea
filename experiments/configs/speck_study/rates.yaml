extends: base.yaml
model:
  name: speck
  options:
    resolution: quarter
    rate_bounds: [0.01, 0.5]
    rate_weight: 30.0
