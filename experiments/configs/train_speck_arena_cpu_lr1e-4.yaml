# The Speck network at the paper's learning rate (1e-4) on dataset_arena_cpu.yaml, for as long as one
# core allows (stop with Ctrl-C and continue with --resume), like train_vision_snn_arena_cpu_lr1e-4.yaml:
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_arena_cpu.yaml --out data/arena_cpu --workers 2
#   spiking-attitude train --config experiments/configs/train_speck_arena_cpu_lr1e-4.yaml --out runs/speck_arena_cpu_lr1e-4
# Deviations from the paper's recipe: quarter resolution and gradient clipping at norm 10 (as train_speck_ship.yaml).
model:
  name: speck
  options:
    resolution: quarter
    crop: null
    channels: [16, 32, 64, 64, 32]
    readout_neurons: 16
    threshold: 1.0
    min_v: -4.0
    bias: true
    readout_filter: true
data:
  splits: ../../data/arena_cpu/splits.yaml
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
  max_steps: 20000
  attitude_weight: 10.0
  rate_weight: 1.0
  grad_clip_norm: 10.0
validation:
  every_steps: 400
run:
  seed: 0
  device: cpu
  threads: 1
  num_workers: 0
  log_every: 20
  checkpoint_every: 100
