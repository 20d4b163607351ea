# The shipped pretrained estimator `vision_snn` (spiking_attitude/pretrained/vision_snn.pt, 2026-12-22): the
# `vision_snn` shipped on 2026-12-17 (the paper's recipe, constant lr 1e-4, about 4 CPU-hours on the 32
# flights of dataset_arena_cpu.yaml, west part of the arena; kept as
# experiments/init/vision_snn_2026-12-17.pt with its card, the file git revision bba61c4 shipped) trained
# on with the CPU recipe (recipes/cpu.yaml) on the first 10 minutes of arena flight of the recipe pool
# (dataset_recipe_cpu_10min.yaml, also the west part), quarter
# resolution (160x120, the whole field of view), one torch thread, 3600 steps (the cosine
# schedule's length), the best validation checkpoint. On the AMD EPYC (AVX2, no AVX512 or AMX) that
# trained it, `run.amp: auto` chose float32: 0.92 CPU-s per step.
# experiments/train_shipped.sh runs the whole pipeline (simulate, train, held-out evaluation, ship):
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_recipe_cpu_10min.yaml --out data/recipe_cpu_10min --workers 2
#   spiking-attitude train --config experiments/configs/train_vision_snn_ship.yaml --out runs/vision_snn_ship
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_heldout_quarter.yaml --out data/heldout_quarter
#   python experiments/evaluate_heldout.py runs/vision_snn_ship/best.pt --data data/heldout_quarter --out runs/vision_snn_ship/heldout
extends: recipes/cpu.yaml
model:
  name: vision_snn
  options:
    resolution: quarter
    crop: null
  init: ../init/vision_snn_2026-12-17.pt
data:
  splits: ../../data/recipe_cpu_10min/splits.yaml
optim:
  max_steps: 3600
validation:
  every_steps: 300
run:
  seed: 0
  device: cpu
  threads: 1
  num_workers: 0
  log_every: 20
  checkpoint_every: 100
  progress: false
