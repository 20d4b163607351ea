# The second recipe study of issue 13: single changes on top of the adopted CPU recipe
# (recipes/cpu.yaml: bfloat16 where the CPU has it, channels-last, warm-up to 3e-4, cosine, clipping),
# where the first study (recipe_cpu.yaml) put each change on top of the paper's constant 1e-4. `vision`
# from scratch at quarter resolution on the first study's 30 minutes of west-arena flight and its four
# validation flights; every run gets the same training CPU time and is read at 15 and 30 CPU-minutes.
# 30, not the first study's 60: five rows had to fit one session on two cores beside the vision_snn
# run of 2026-12-25 (each row about 35 minutes of wall time on one core). No test set is touched.
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_recipe_cpu_30min.yaml --out data/recipe_cpu_30min --workers 2
#   python experiments/run_study.py experiments/studies/recipe_cpu_next.yaml --out studies/recipe_cpu_next [--only RUN ...]
# Rows: `cpu` is the recipe as adopted (the first study's `schedule` row, on this machine); every
# other row is `cpu` plus ONE change.
name: recipe_cpu_next
description: vision from scratch at quarter resolution, the CPU recipe plus one change per row, 30 CPU-minutes each on 30 minutes of arena flight; validation ratios only.
base: ../configs/train_vision_recipe_next.yaml
budget:
  cpu_minutes: 30
  readings: [15, 30]
  validate_every_cpu_minutes: 5
runs:
  cpu: {}
  standardised:
    model: {options: {output_scaling: standardised}}
  no_polarity_flip:
    data: {flip_polarity: 0.0}
  batch16:
    optim: {batch_size: 16}
  long_windows:
    data: {window_frames: 20, slice_frames: 200}
threads: 1
