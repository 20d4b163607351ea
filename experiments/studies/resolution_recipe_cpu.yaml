# The paper's resolution study (its Fig. 4) at CPU scale: `vision` at half resolution (320x240, the
# paper's) against quarter (160x120, every fourth sensor pixel), the same field of view, the same
# flights (dataset_resolution_cpu.yaml: 10 minutes of west arena at half resolution, which a quarter
# model reads subsampled by 2), the CPU recipe of the network comparison (recipes/cpu.yaml through
# train_vision_recipe_next.yaml: warm-up to 3e-4, cosine to 5 %, clipping at 1, bfloat16 where the CPU
# has it natively), from scratch, one torch thread. best.pt selected on the pool's validation flights
# 1201-1204; each run then scored once on the held-out flights at half resolution
# (dataset_heldout.yaml: 60 s of unseen east arena over seeds 901-904, 20 s each of office, outdoor,
# poster), whole sequences without reset, `fc` and `gt` labels. The paper found a clear prediction
# delay and a higher error at quarter resolution, half and full close.
#
# The cut scale: every run takes the same 3000 optimiser steps (the paper trains both resolutions
# alike), not the same CPU time. A half-resolution step costs about 3.3 times a quarter one (1.56
# against 0.48 CPU-s on an AMD EPYC with AVX512-BF16), so at the network comparison's 30 CPU-minutes
# a half run would stop after about 1100 steps, before the rate output starts to learn (the network
# comparison's `vision` held the rate at the mean label until about 2000 steps): an equal-CPU study
# would compare an untrained half against a trained quarter. 3000 steps are about 78 CPU-minutes at
# half resolution and 24 at quarter. Full resolution needs a full-resolution dataset (another 4 times
# the simulator's and the network's cost) and is left out.
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_resolution_cpu.yaml --out data/resolution_cpu --workers 2
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_heldout.yaml --out data/heldout --workers 2
#   python experiments/run_study.py experiments/studies/resolution_recipe_cpu.yaml --out studies/resolution_recipe_cpu [--only RUN ...]
# Rows `<row>_s1` and `_s2` repeat a row with training seeds 1 and 2 (same data), for the spread a
# finding needs (experiments/study_results.py: three seeds, ranges apart).
name: resolution_recipe_cpu
description: vision at half against quarter resolution with the CPU recipe, 3000 steps each from scratch on 10 minutes of west-arena flight, scored on the held-out flights.
base: ../configs/train_vision_recipe_next.yaml
common:
  data: {splits: ../../data/resolution_cpu/splits.yaml}
  optim: {max_steps: 3000}
  validation: {every_steps: 500}
runs:
  half: {model: {options: {resolution: half}}}
  quarter: {model: {options: {resolution: quarter}}}
  half_s1: {model: {options: {resolution: half}}, run: {seed: 1}}
  quarter_s1: {model: {options: {resolution: quarter}}, run: {seed: 1}}
  half_s2: {model: {options: {resolution: half}}, run: {seed: 2}}
  quarter_s2: {model: {options: {resolution: quarter}}, run: {seed: 2}}
test:
  arena: ../../data/heldout/test_arena/*.h5
  office: ../../data/heldout/test_office/*.h5
  outdoor: ../../data/heldout/test_outdoor/*.h5
  poster: ../../data/heldout/test_poster/*.h5
threads: 1
labels: [fc, gt]
