# The held-out test flights of dataset_heldout.yaml (the same scenes, seeds, envelopes and durations,
# so the same flights and labels) simulated at quarter resolution, as the shipped estimators read them:
# a fifth of the half-resolution simulation's cost. The shipped estimators of 2026-12-22 are scored on
# these (experiments/evaluate_heldout.py); never trained on, never used to select a model.
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_heldout_quarter.yaml --out data/heldout_quarter
# 60 s of arena flight over four seeds in the unseen east part of the arena (training flights stay in
# the west part), and 20 s each of office, outdoor and poster (two flights of 10 s each).
name: heldout_quarter
description: held-out test flights (arena east part, office, outdoor, poster), quarter resolution
resolution: quarter
scene_seed: 0
camera_seed: 0
splits:
  test_arena:
    - scene: arena
      duration_s: 15
      seeds: [901, 902, 903, 904]
      envelope: {centre: [0.0, 2.0], half_extent: [3.0, 1.0]}
  test_office:
    - {scene: office, duration_s: 10, seeds: [911, 912]}
  test_outdoor:
    - {scene: outdoor, duration_s: 10, seeds: [921, 922]}
  test_poster:
    - {scene: poster, duration_s: 10, seeds: [931, 932]}
