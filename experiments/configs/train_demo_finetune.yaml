# The demo as a fine-tune: the shipped `vision` estimator adapted to the demo's flights.
# spiking-attitude demo --out DIR --train-config experiments/configs/train_demo_finetune.yaml
#
# Same as train_demo.yaml except that training starts from the shipped weights (model.init; a fresh
# Adam at step 0) at the paper's learning rate 1e-4: at 3e-4 the first 300 steps made the shipped
# weights worse on the demo's test flight. The demo evaluates the starting weights on the test flight
# first, so its summary shows what these 300 steps add (see the README for the measured figures).
model:
  name: vision
  options:
    resolution: quarter
    crop: null
  init: vision
data:
  splits: ../../demo_run/data/splits.yaml
  window_us: 5000
  labels: fc
  slice_frames: 100
  window_frames: 10
  flip_polarity: 0.5
  flip_left_right: 0.5
  flip_up_down: 0.5
optim:
  lr: 1.0e-4
  batch_size: 8
  max_steps: 300
  attitude_weight: 10.0
  rate_weight: 1.0
validation:
  every_steps: 150
run:
  seed: 0
  device: auto
  num_workers: 0
  log_every: 10
  checkpoint_every: 100
