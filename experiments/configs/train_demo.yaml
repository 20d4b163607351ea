# The demo from scratch (spiking-attitude demo --out DIR --train-config THIS), sized for a few minutes on
# 2 CPU cores; the demo's default, train_demo_finetune.yaml, extends it.
# The demo points data.splits at the flights it simulates (DIR/data/splits.yaml); to train on your own
# split file: spiking-attitude train --config THIS --out RUN after editing data.splits.
#
# The CPU recipe (recipes/cpu.yaml: warm-up and cosine to a peak of 3e-4,
# gradient clipping, bfloat16 where the CPU has it natively; docs/training.md) at the demo's scale:
# quarter resolution (160x120, the full field of view) instead of half, 300 steps (2.4 minutes of
# frames) with 30 warm-up steps, so that simulation, training and evaluation fit 10 minutes on 2
# cores. At this budget a network trained from scratch does not yet beat the mean-label predictor by
# much (docs/results.md); the default demo fine-tunes the shipped `vision`.
extends: recipes/cpu.yaml
model:
  name: vision
  options:
    resolution: quarter
    crop: null
data:
  splits: ../../demo_run/data/splits.yaml
optim:
  max_steps: 300
  warmup_steps: 30
validation:
  every_steps: 150
run:
  seed: 0
  device: auto
  num_workers: 0
  log_every: 10
  checkpoint_every: 100
