# The shipped speck_hybrid (issue 16, item 2): end-to-end fine-tuning, 400 steps of the CPU recipe
# (50 warm-up steps), from experiments/init/speck_hybrid_distilled.pt: the warm start of
# experiments/init/speck_hybrid_from_vision_snn.pt whose chip encoder was distilled from the shipped
# vision_snn's encoder spikes for 400 steps (244 CPU-s on the AMD EPYC, float32, one thread):
#   python experiments/speck_hybrid_init.py --out experiments/init/speck_hybrid_from_vision_snn.pt
#   python experiments/speck_hybrid_distill.py --config experiments/configs/train_speck_hybrid.yaml --steps 400 --out experiments/init/speck_hybrid_distilled.pt
#   spiking-attitude train --config experiments/configs/train_speck_hybrid_ship.yaml --out runs/speck_hybrid_ship
# About 230 CPU-s of training; best validation at step 400 (docs/speck.md).
extends: recipes/cpu.yaml
model:
  name: speck_hybrid
  options:
    resolution: quarter
    crop: null
  init: ../init/speck_hybrid_distilled.pt
data:
  splits: ../../data/recipe_cpu_10min/splits.yaml
optim:
  max_steps: 400
  warmup_steps: 50
validation:
  every_steps: 200
run:
  seed: 0
  device: cpu
  threads: 1
  num_workers: 0
  log_every: 20
  checkpoint_every: 50
  progress: false
