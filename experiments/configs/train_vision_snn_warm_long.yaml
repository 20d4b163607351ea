# vision_snn, warm start at the CPU recipe's peak and 3.3 times the steps (issue 13, 2026-12-24).
# From the `vision_snn` shipped on 2026-12-23 (experiments/init/vision_snn_2026-12-23.pt, the same file
# as spiking_attitude/pretrained/vision_snn.pt), recipes/cpu.yaml (warm-up over 300 steps to a peak of
# 3e-4, cosine to 5 %, clipping at 1) instead of the warm-start recipe's 1e-4: at 1e-4 nothing moved
# vision_snn on any data tried (docs/log/2026-12-23-variety.md), and an 8000-step schedule leaves the
# restart's dip (about 1000 steps at 3e-4, docs/log/2026-12-22-recipe.md) a small share of the run.
# The same 30-minute west-arena pool and validation flights as the shipped run; selection on them.
# 8000 steps is what one core of a 2-core AMD EPYC with AVX512-BF16 trains in about an hour with
# both runs of the night side by side (run.amp: auto chooses bfloat16; measured 0.45 s per step,
# 160-180 frames/s); on a float32-only machine about 2.5 hours.
#   spiking-attitude train --config experiments/configs/train_vision_snn_warm_long.yaml --out runs/vision_snn_warm_long
extends: recipes/cpu.yaml
model:
  name: vision_snn
  options:
    resolution: quarter
    crop: null
  init: ../init/vision_snn_2026-12-23.pt
data:
  splits: ../../data/recipe_cpu_30min/splits.yaml
optim:
  max_steps: 8000
validation:
  every_steps: 600
run:
  seed: 0
  device: cpu
  threads: 1
  num_workers: 0
  log_every: 50
  checkpoint_every: 200
  progress: false
