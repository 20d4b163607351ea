# The CPU recipe: recipes/paper.yaml with the deviations below, each measured by the recipe study of
# issue 13 (experiments/studies/recipe_cpu.yaml and recipe_cpu_combined.yaml; figures, plot and
# commands: docs/training.md, the record of the runs: docs/log/2026-12-22-recipe.md). Everything the
# paper fixes and this file does not name (slices of 100 frames, windows of 10 with the memory carried,
# MSE with attitude weight 10, batch 8, the three flips at 0.5) stays the paper's.
#
# Deviations and why:
# - run.amp bfloat16 + channels_last (row `throughput`): the same updates, 3.0x the frames per CPU-second
#   on a CPU with AMX / AVX512-BF16 (vision, quarter resolution, one thread: 88 -> 265 frames/s); the
#   validation curve per CPU-minute is the paper's curve moved left. On a CPU without AMX or
#   AVX512-BF16 bfloat16 is slower than float32: set `run.amp: false` there (the trainer warns).
#   Validation stays float32 (validation.precision), so every row is scored alike.
# - optim.schedule cosine with 300 warm-up steps, a peak of 3e-4 (3x the paper's constant 1e-4) decaying
#   to 5 % of it, and gradient-norm clipping at 1 (row `schedule`): the best single change at 30 and
#   60 CPU-minutes. A peak of 1e-3 saturated the ConvGRU (candidate |c| > 0.95 on 99 % of its units,
#   output MASD 6e-5 rad, a constant predictor) by step 1000; 3e-4 kept it healthy.
# - model.options.output_scaling standardised: the network predicts z-scores of the training labels
#   (mean and std stored in the checkpoint and applied inside the model, so every consumer still gets
#   rad and rad/s). Adam moves an output by about lr per step whatever its scale, and the labels' stds
#   differ by 5x (attitude 0.1 rad, rate 0.6 rad/s): standardised, one lr suits all four outputs.
#   Measured in combination (recipe_cpu_combined.yaml), not yet alone (the `standardised` row of the
#   study was not run: docs/training.md).
extends: paper.yaml
model:
  options:
    output_scaling: standardised
optim:
  lr: 3.0e-4
  schedule: cosine
  warmup_steps: 300
  final_lr_fraction: 0.05
  grad_clip_norm: 1.0
validation:
  precision: float32
run:
  amp: auto
  amp_dtype: bfloat16
  channels_last: true
