# `vision` at half resolution for a few hours on a 2-core CPU, on the arena flights of dataset_paper_cpu.yaml
# (the shipped `vision` comes from train_vision_ship.yaml instead, at quarter resolution):
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_paper_cpu.yaml --out data/paper_cpu
#   spiking-attitude train --config experiments/configs/train_vision_cpu.yaml --out runs/vision_cpu
# (paths below are relative to this file: data/paper_cpu at the repository root).
#
# The paper's recipe at the paper's resolution (half, 320x240, full field of view), except the
# learning rate (3e-4 instead of 1e-4, for the CPU budget) and the length of training.
model:
  name: vision
  options:
    resolution: half
    crop: null
data:
  splits: ../../data/paper_cpu/splits.yaml
  window_us: 5000
  labels: fc
  slice_frames: 100
  window_frames: 10
  flip_polarity: 0.5
  flip_left_right: 0.5
  flip_up_down: 0.5
optim:
  lr: 3.0e-4
  batch_size: 8
  max_steps: 6000
  attitude_weight: 10.0
  rate_weight: 1.0
validation:
  every_steps: 500
  max_frames: 4000
run:
  seed: 0
  device: auto
  num_workers: 1
  log_every: 20
  checkpoint_every: 250
