# The base of the second recipe study (experiments/studies/recipe_cpu_next.yaml): the CPU recipe
# (recipes/cpu.yaml) for `vision` at quarter resolution, from scratch, on the same 30 minutes of
# west-arena flight and validation flights as the first study (data/recipe_cpu_30min holds the files of
# the first 90 flights of the recipe_cpu pool), one torch thread. The study sizes every run by CPU
# time (max_steps and validation cadence are set per run from its measured CPU time per step).
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_recipe_cpu_30min.yaml --out data/recipe_cpu_30min --workers 2
extends: recipes/cpu.yaml
model:
  name: vision
  options:
    resolution: quarter
    crop: null
data:
  splits: ../../data/recipe_cpu_30min/splits.yaml
optim:
  max_steps: 1000
validation:
  every_steps: 200
run:
  seed: 0
  device: cpu
  threads: 1
  num_workers: 0
  log_every: 20
  checkpoint_every: 200
  progress: false
