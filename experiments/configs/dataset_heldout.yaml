# The held-out test flights of the shipped estimators: simulated with seeds no other config uses, never
# trained on and never used to select a model or tune a recipe (validation flights do that). Stored at
# half resolution; a quarter-resolution model reads them subsampled by 2 (the every-fourth-pixel grid).
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_heldout.yaml --out data/heldout
# 60 s of arena flight over four seeds in the unseen east part of the arena (training flights stay in
# the west part), and 20 s each of office, outdoor and poster (two flights of 10 s each).
name: heldout
description: held-out test flights (arena east part, office, outdoor, poster), half resolution
resolution: half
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
