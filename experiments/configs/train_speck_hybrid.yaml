# speck_hybrid (issue 16, item 2): the Speck encoder (three ConvIF cores) with vision_snn's LIF memory,
# decoder and predictor on the host, warm-started from the shipped vision_snn
# (experiments/init/speck_hybrid_from_vision_snn.pt, made by
#   python experiments/speck_hybrid_init.py --out experiments/init/speck_hybrid_from_vision_snn.pt
# from spiking_attitude/pretrained/vision_snn.pt of git 13775da), the CPU recipe, 1500 steps (about
# 0.6 CPU-s per step on the AMD EPYC, float32, one thread), validated every 300 steps. Trained end to
# end like this it stayed at the mean label (validation ratio 1.03 / 1.005 at step 600, stopped);
# experiments/speck_hybrid_distill.py uses this config's data and init to distil the chip encoder
# first, and train_speck_hybrid_ship.yaml fine-tunes the result (docs/speck.md).
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_recipe_cpu_10min.yaml --out data/recipe_cpu_10min --workers 2
#   spiking-attitude train --config experiments/configs/train_speck_hybrid.yaml --out runs/speck_hybrid
extends: recipes/cpu.yaml
model:
  name: speck_hybrid
  options:
    resolution: quarter
    crop: null
  init: ../init/speck_hybrid_from_vision_snn.pt
data:
  splits: ../../data/recipe_cpu_10min/splits.yaml
optim:
  max_steps: 1500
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
