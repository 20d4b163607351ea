# The first 10 minutes (30 flights of 20 s, seeds 1001-1030) of the pool of dataset_recipe_cpu.yaml,
# with its four validation flights: the same seeds, scene, envelope and resolution, so the files are
# those of the pool's first 30 flights. The reshipped `vision` and `vision_snn` of 2026-12-22 trained
# on it: on that day's machine (AMD EPYC, AVX2, no AVX512) the simulator took about 4 CPU-seconds per
# simulated second at quarter resolution, and 10 minutes of flight was what the session could make
# before training (docs/log/2026-12-22-recipe.md).
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_recipe_cpu_10min.yaml --out data/recipe_cpu_10min --workers 2
name: recipe_cpu_10min
description: the first 30 x 20 s arena training flights (west part) of the recipe_cpu pool and its 4 x 10 s validation flights, quarter resolution
resolution: quarter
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
