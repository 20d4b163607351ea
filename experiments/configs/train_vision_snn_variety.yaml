# `vision_snn` trained on from the one shipped on 2026-12-23 (kept as experiments/init/vision_snn_2026-12-23.pt)
# with the warm-start recipe (recipes/cpu_finetune.yaml) on the variety pool
# (dataset_recipe_cpu_variety.yaml: the 30-minute west-arena pool plus 10 minutes in three other
# arenas, scene seeds 1-3), selected on that pool's validation flights (four west-arena flights and
# one in each other arena). Quarter resolution, one torch thread. The question it answers: does
# flying in more places carry further to the unseen east arena and scenes than more passes over
# the same west arena (docs/log/2026-12-23-variety.md)?
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_recipe_cpu_variety.yaml --out data/recipe_cpu_variety --workers 2
#   spiking-attitude train --config experiments/configs/train_vision_snn_variety.yaml --out runs/vision_snn_variety
extends: recipes/cpu_finetune.yaml
model:
  name: vision_snn
  options:
    resolution: quarter
    crop: null
  init: ../init/vision_snn_2026-12-23.pt
data:
  splits: ../../data/recipe_cpu_variety/splits.yaml
optim:
  max_steps: 3600
validation:
  every_steps: 600
run:
  seed: 0
  device: cpu
  threads: 1
  num_workers: 0
  log_every: 20
  checkpoint_every: 100
  progress: false
