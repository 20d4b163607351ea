extends: base.yaml
model:
  name: speck
  options:
    resolution: quarter
    readout_layer: c4
