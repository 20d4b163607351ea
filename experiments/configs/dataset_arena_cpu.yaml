# dataset_ship_cpu.yaml with four times the training flights (32 x 20 s, 10.7 minutes; 12 minutes of
# flight in all) at quarter resolution: the data for the longer CPU trainings (train_vision_arena_cpu*.yaml).
# Val, test, office and poster flights are those of dataset_ship_cpu, so figures compare directly.
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_arena_cpu.yaml --out data/arena_cpu --workers 2
# (about 25 minutes on 2 cores; copying data/ship_cpu's files into data/arena_cpu first reuses them.)
name: arena_cpu
description: 32 arena training flights (west part), arena val (west part), arena test (unseen east part), office and poster test, quarter resolution
resolution: quarter
scene_seed: 0
camera_seed: 0
splits:
  train:
    - scene: arena
      duration_s: 20
      seeds: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32]
      envelope: {centre: [0.0, -1.5], half_extent: [3.0, 1.5]}
  val:
    - scene: arena
      duration_s: 10
      seeds: [101, 102]
      envelope: {centre: [0.0, -1.5], half_extent: [3.0, 1.5]}
  test:
    - scene: arena
      duration_s: 15
      seeds: [201, 202]
      envelope: {centre: [0.0, 2.0], half_extent: [3.0, 1.0]}
  test_office:
    - {scene: office, duration_s: 10, seeds: [301]}
  test_poster:
    - {scene: poster, duration_s: 10, seeds: [501]}
