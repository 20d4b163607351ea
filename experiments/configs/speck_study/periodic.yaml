extends: base.yaml
model:
  name: speck
  options:
    resolution: quarter
    surrogate: periodic_exponential
