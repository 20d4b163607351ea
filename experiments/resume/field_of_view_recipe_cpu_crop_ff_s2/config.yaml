model:
  name: vision_ff
  options:
    resolution: quarter
    crop:
    - 80
    - 60
  init: null
data:
  splits: ../../../../data/recipe_cpu_30min/splits.yaml
  window_us: 5000
  resolution: quarter
  crop:
  - 80
  - 60
  labels: fc
  aux: null
  slice_frames: 100
  window_frames: 10
  flip_polarity: 0.5
  flip_left_right: 0.5
  flip_up_down: 0.5
optim:
  lr: 0.0003
  batch_size: 8
  epochs: null
  max_steps: 11820
  attitude_weight: 10.0
  rate_weight: 1.0
  weight_decay: 0.0
  grad_clip_norm: 1.0
  schedule: cosine
  warmup_steps: 300
  final_lr_fraction: 0.05
validation:
  enabled: true
  every_steps: 1970
  max_frames: null
  precision: float32
run:
  seed: 2
  device: cpu
  amp: auto
  amp_dtype: bfloat16
  num_workers: 0
  threads: 1
  channels_last: true
  log_every: 20
  checkpoint_every: 200
  progress: false
  tensorboard: false
