# The recipe study's combinations (experiments/studies/recipe_cpu.yaml has the single changes): the
# same base, data, validation flights and budget, so its rows compare with that study's directly.
#   python experiments/run_study.py experiments/studies/recipe_cpu_combined.yaml --out studies/recipe_cpu_combined [--only RUN ...]
# `combined`: throughput (bfloat16 autocast, channels-last) + standardised outputs + the schedule
# (warm-up to 3e-4, cosine decay, gradient clipping at 1).
name: recipe_cpu_combined
description: vision at quarter resolution, combinations of the recipe study's changes, 60 CPU-minutes each on 30 minutes of arena flight; validation ratios only.
base: ../configs/train_vision_recipe_study.yaml
budget:
  cpu_minutes: 60
  readings: [15, 30, 60]
  validate_every_cpu_minutes: 5
runs:
  combined:
    model: {options: {output_scaling: standardised}}
    optim: {lr: 3.0e-4, schedule: cosine, warmup_steps: 300, final_lr_fraction: 0.05, grad_clip_norm: 1.0}
    run: {amp: auto, channels_last: true}
threads: 1
