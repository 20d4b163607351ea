# vision_snn on dataset_arena_cpu.yaml (32 arena training flights, quarter resolution) at learning rate 1.0e-4:
# the longer CPU training that asks whether the network gets past the mean-label predictor when it sees
# four times the shipped estimators' flights, for as long as one core allows (one torch thread; stop and
# continue with --resume). Deviations from the paper: quarter resolution.
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_arena_cpu.yaml --out data/arena_cpu --workers 2
#   spiking-attitude train --config experiments/configs/train_vision_snn_arena_cpu_lr1e-4.yaml --out runs/vision_snn_arena_cpu_lr1e-4
model:
  name: vision_snn
  options:
    resolution: quarter
    crop: null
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
validation:
  every_steps: 400
run:
  seed: 0
  device: cpu
  threads: 1
  num_workers: 0
  log_every: 20
  checkpoint_every: 100
