extends: base.yaml
model:
  name: speck
  options:
    resolution: quarter
    min_v: -1.0
    surrogate: periodic_exponential
    rate_bounds: [0.01, 0.5]
    rate_weight: 30.0
    readout_layer: c4
