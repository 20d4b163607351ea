# The learning-efficiency study of issue 13: what makes `vision` learn per CPU-minute. Every run gets
# the same training CPU time on the same data (the first 30 minutes of the arena pool of
# dataset_recipe_cpu.yaml, validated on its four validation flights; the data-scaling rows vary it)
# and is read at 15, 30 and 60 CPU-minutes. No test set is touched: the held-out flights (dataset_heldout.yaml) score only the estimators finally shipped.
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_recipe_cpu.yaml --out data/recipe_cpu
#   python experiments/subset_splits.py data/recipe_cpu/splits.yaml --train-minutes 30 --out data/recipe_cpu/splits_30min.yaml
#   python experiments/run_study.py experiments/studies/recipe_cpu.yaml --out studies/recipe_cpu [--only RUN ...]
# Rows: `paper` is the current recipe (the paper's, float32). `throughput` adds bfloat16 autocast where
# the CPU has AMX or AVX512-BF16 (`amp: auto`; float32 elsewhere, where bf16 is 11x slower) and
# channels-last, which change how many frames a CPU-minute trains, not the update itself (checked by
# its curve against `paper`); every later row is `throughput` plus ONE change. `combined_lr1e-3` is
# the first candidate (standardised outputs and the schedule at a peak of 1e-3): its ConvGRU saturated
# in an exploratory run (docs/log), hence the schedule's peak of 3e-4. The best combination is the
# study recipe_cpu_combined.yaml, written after these rows were read.
name: recipe_cpu
description: vision at quarter resolution, 60 CPU-minutes per run on 30 minutes of arena flight; validation ratios only.
base: ../configs/train_vision_recipe_study.yaml
budget:
  cpu_minutes: 60
  readings: [15, 30, 60]
  validate_every_cpu_minutes: 5
runs:
  paper: {}
  throughput:
    run: {amp: auto, channels_last: true}
  standardised:
    model: {options: {output_scaling: standardised}}
    run: {amp: auto, channels_last: true}
  schedule:
    optim: {lr: 3.0e-4, schedule: cosine, warmup_steps: 300, final_lr_fraction: 0.05, grad_clip_norm: 1.0}
    run: {amp: auto, channels_last: true}
  batch16:
    optim: {batch_size: 16}
    run: {amp: auto, channels_last: true}
  long_windows:
    data: {window_frames: 20, slice_frames: 200}
    run: {amp: auto, channels_last: true}
  no_polarity_flip:
    data: {flip_polarity: 0.0}
    run: {amp: auto, channels_last: true}
  less_hover:
    data:
      splits: ../../data/recipe_cpu_aggressive/splits.yaml
      val: [../../data/recipe_cpu/val/arena_1201.h5, ../../data/recipe_cpu/val/arena_1202.h5,
            ../../data/recipe_cpu/val/arena_1203.h5, ../../data/recipe_cpu/val/arena_1204.h5]
    run: {amp: auto, channels_last: true}
  combined_lr1e-3:
    model: {options: {output_scaling: standardised}}
    optim: {lr: 1.0e-3, schedule: cosine, warmup_steps: 300, final_lr_fraction: 0.05, grad_clip_norm: 1.0}
    run: {amp: auto, channels_last: true}
threads: 1
