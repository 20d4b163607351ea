# The CPU recipe: recipes/paper.yaml with the deviations below, each measured by the recipe study of
# issue 13 (experiments/studies/recipe_cpu.yaml and recipe_cpu_combined.yaml; figures, plot and
# commands: docs/training.md, the record of the runs: docs/log/2026-12-22-recipe.md). Everything the
# paper fixes and this file does not name (slices of 100 frames, windows of 10 with the memory carried,
# MSE with attitude weight 10, batch 8, the three flips at 0.5) stays the paper's.
#
# Deviations and why:
# - run.amp auto + channels_last (row `throughput`): bfloat16 autocast where the CPU has AMX or
#   AVX512-BF16 (or on a GPU), float32 elsewhere (train/precision.py detects it; the run records it).
#   The same updates, 3.0x the frames per CPU-second on an Intel Xeon with AMX (vision, quarter
#   resolution, one thread: 88 -> 265 frames/s), 1.7x on an AMD EPYC with AVX512-BF16 and no AMX
#   (138 -> 234); on an AMD EPYC with AVX2 only bfloat16 was 11x slower than float32
#   (benchmarks/bench_training.py), hence `auto`, not `true`. Channels-last: 1.23x
#   in float32 on the Xeon, 1.03x on the EPYC. Validation stays float32 (validation.precision), so
#   every run is scored alike.
# - optim.schedule cosine with 300 warm-up steps, a peak of 3e-4 (3x the paper's constant 1e-4) decaying
#   to 5 % of it, and gradient-norm clipping at 1 (row `schedule`): the best single change at 30 and
#   60 CPU-minutes. A peak of 1e-3 saturated the ConvGRU (candidate |c| > 0.95 on 99 % of its units,
#   output MASD 6e-5 rad, a constant predictor) by step 1000; 3e-4 kept it healthy.
#
# Measured on top of this recipe and not adopted (experiments/studies/recipe_cpu_next.yaml, 2026-12-25:
# `vision` from scratch, 30 CPU-minutes a row, one seed, AMD EPYC with AVX512-BF16; docs/training.md):
# - model.options.output_scaling standardised (the network predicts z-scores of the training labels;
#   available to any config): validation 0.66 / 0.32 and loss 0.0274 against this recipe's 0.59 / 0.33
#   and 0.0245, the attitude worse.
# - optim.batch_size 16: 11 % more frames per CPU-second (190 against 171) but half the steps;
#   0.73 / 0.36, loss 0.0337.
# - data.flip_polarity 0: learns the rate first, then falls behind; 0.66 / 0.40, loss 0.0330.
# - data.window_frames 20, slice_frames 200: 0.69 / 0.41, loss 0.0357.
extends: paper.yaml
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
