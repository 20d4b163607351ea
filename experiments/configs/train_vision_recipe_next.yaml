# The base of the second recipe study (experiments/studies/recipe_cpu_next.yaml): the CPU recipe
# (recipes/cpu.yaml) for `vision` at quarter resolution, from scratch, on the same 30 minutes of
# west-arena flight and validation flights as the first study (data/recipe_cpu_30min holds the files of
# the first 90 flights of the recipe_cpu pool), one torch thread. It is train_vision_warm_long.yaml's
# base (train_vision_snn_warm_long.yaml: cpu.yaml, that pool, the same run settings) with `vision` from
# scratch. max_steps and the validation cadence given here are the study's smoke-test defaults: a
# budget study sets both per run from its measured CPU time per step.
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_recipe_cpu_30min.yaml --out data/recipe_cpu_30min --workers 2
extends: train_vision_snn_warm_long.yaml
model:
  name: vision
  init: null
optim:
  max_steps: 1000
validation:
  every_steps: 200
run:
  log_every: 20
