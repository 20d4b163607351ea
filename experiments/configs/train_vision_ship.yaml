# The shipped pretrained estimator `vision` (spiking_attitude/pretrained/vision.pt), trained in well under
# an hour on one core of a 2-core CPU shared with other jobs:
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_ship_cpu.yaml --out data/ship_cpu --workers 2
#   spiking-attitude train --config experiments/configs/train_vision_ship.yaml --out runs/vision_ship
#   spiking-attitude evaluate --checkpoint runs/vision_ship/best.pt --data data/ship_cpu/test/*.h5 --out runs/vision_ship/eval
#   python experiments/ship_pretrained.py runs/vision_ship --name vision --metrics runs/vision_ship/eval/metrics.json
# (data paths are relative to this file: data/ship_cpu at the repository root).
#
# The paper's recipe (slices of 100 frames, truncated BPTT on windows of 10 frames, MSE with weight 10
# on attitude, flips) with three deviations for the CPU budget, all ours: quarter resolution (160x120,
# the whole field of view) instead of half, a learning rate of 1e-3 instead of 1e-4, and a training
# run of minutes instead of hours. A few hours: train_vision_cpu.yaml; the paper's scale: train_vision_paper.yaml.
model:
  name: vision
  options:
    resolution: quarter
    crop: null
data:
  splits: ../../data/ship_cpu/splits.yaml
  window_us: 5000
  labels: fc
  slice_frames: 100
  window_frames: 10
  flip_polarity: 0.5
  flip_left_right: 0.5
  flip_up_down: 0.5
optim:
  lr: 1.0e-3
  batch_size: 8
  max_steps: 1000
  attitude_weight: 10.0
  rate_weight: 1.0
validation:
  every_steps: 200
run:
  seed: 0
  device: cpu
  threads: 1
  num_workers: 0
  log_every: 20
  checkpoint_every: 100
