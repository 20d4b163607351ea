# vision, warm start at the CPU recipe's peak (issue 13, 2026-12-24): the test that made vision_snn better
# (train_vision_snn_warm_long.yaml: 8000 steps of recipes/cpu.yaml from the shipped weights, validation
# 0.64 / 0.69 to 0.55 / 0.46) applied to `vision`. From the `vision` shipped on 2026-12-23 (the same
# file as experiments/init/vision_2026-12-23b.pt and spiking_attitude/pretrained/vision.pt), cpu.yaml's
# warm-up over 300 steps to 3e-4 and cosine to 5 %, instead of the 1e-4 of the warm-start recipe that
# gave the shipped run (0.41 / 0.20 to 0.37 / 0.19 in 4200 steps). 6000 steps: what one core of a 2-core
# AMD EPYC with AVX512-BF16 trains in about 45 minutes beside a CI run (run.amp: auto chooses bfloat16).
# It is train_vision_snn_warm_long.yaml with the other model and its weights and 6000 steps: the same
# 30-minute west-arena pool, validation flights and run settings; selection on the validation flights.
#   spiking-attitude train --config experiments/configs/train_vision_warm_long.yaml --out runs/vision_warm_long
extends: train_vision_snn_warm_long.yaml
model:
  name: vision
  init: ../init/vision_2026-12-23b.pt
optim:
  max_steps: 6000
