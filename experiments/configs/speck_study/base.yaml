extends: ../recipes/cpu.yaml
model:
  name: speck
  options:
    resolution: quarter
    crop: null
data:
  splits: ../../../data/recipe_cpu_10min/splits.yaml
optim:
  max_steps: 240
  warmup_steps: 40
validation:
  every_steps: 120
run:
  seed: 0
  device: cpu
  threads: 1
  num_workers: 0
  log_every: 20
  checkpoint_every: 60
  progress: false
