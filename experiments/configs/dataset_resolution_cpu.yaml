# The resolution study's pool (experiments/studies/resolution_recipe_cpu.yaml): the flights of
# dataset_recipe_cpu_10min.yaml (30 x 20 s of west arena, seeds 1001-1030, and the validation flights
# 1201-1204), the same seeds, scene and envelope, simulated at half resolution (320x240, the paper's).
# A quarter-resolution model reads these files subsampled by 2 (every fourth sensor pixel), so both
# resolutions of the study train on the same flights. Ten minutes, not the 30 of the network
# comparison: half resolution costs the simulator about five times quarter's CPU time.
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_resolution_cpu.yaml --out data/resolution_cpu --workers 2
name: resolution_cpu
description: the 30 x 20 s arena training flights (west part) and 4 x 10 s validation flights of recipe_cpu_10min, half resolution
resolution: half
scene_seed: 0
camera_seed: 0
splits:
  train:
    - scene: arena
      duration_s: 20
      seeds: [1001, 1002, 1003, 1004, 1005, 1006, 1007, 1008, 1009, 1010, 1011, 1012, 1013, 1014, 1015, 1016, 1017, 1018, 1019, 1020, 1021, 1022, 1023, 1024, 1025, 1026, 1027, 1028, 1029, 1030]
      envelope: {centre: [0.0, -1.5], half_extent: [3.0, 1.5]}
  val:
    - scene: arena
      duration_s: 10
      seeds: [1201, 1202, 1203, 1204]
      envelope: {centre: [0.0, -1.5], half_extent: [3.0, 1.5]}
