# The shipped pretrained estimator `vision_gyro` (spiking_attitude/pretrained/vision_gyro.pt, 2026-12-25):
# run `vision_gyro_s1` of the network comparison (experiments/studies/network_comparison_recipe_cpu.yaml,
# issue 15), as it ran: the paper's VisionGyro (the gyroscope as a second input) from scratch with the
# CPU recipe (train_vision_recipe_next.yaml: recipes/cpu.yaml, warm-up to 3e-4, cosine to 5 %, clipping
# at 1) on the first 30 minutes of arena flight of the recipe pool (dataset_recipe_cpu_30min.yaml, west
# part of the arena), quarter resolution, training seed 1, one torch thread. 3399 steps are the study's
# 30 CPU-minutes at its calibration (0.53 CPU-s per step on an AMD EPYC with AVX512-BF16, no AMX, where
# `run.amp: auto` chooses bfloat16); validation every 566 steps, best.pt at step 3399. Seed 1 was chosen
# among the study's seeds 0-2 by validation loss (0.0128 against 0.0143 and 0.0168), before the
# held-out flights were looked at for the choice. The record: docs/log/2026-12-25-seeds.md.
#   bash experiments/train_shipped.sh vision_gyro
extends: train_vision_recipe_next.yaml
model:
  name: vision_gyro
run:
  seed: 1
optim:
  max_steps: 3399
  epochs: null
validation:
  every_steps: 566
