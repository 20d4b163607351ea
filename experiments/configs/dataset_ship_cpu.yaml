# The dataset of the shipped pretrained estimator speck (vision and vision_snn: dataset_arena_cpu.yaml): what a 2-core CPU
# simulates in about ten minutes (4 minutes of flight), at quarter resolution (160x120, the whole field
# of view), the resolution the CPU-scale training configs read.
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_ship_cpu.yaml --out data/ship_cpu --workers 2
#
# Like dataset_paper_cpu.yaml (and the paper): training and validation over the west part of the
# arena, the arena test over the unseen east part, plus short office and poster flights to see
# generalisation. The paper-scale dataset is dataset_paper_cpu.yaml (half resolution, 22 minutes).
name: ship_cpu
description: arena train/val (west part), arena test (unseen east part), office and poster test, quarter resolution
resolution: quarter
scene_seed: 0
camera_seed: 0
splits:
  train:
    - scene: arena
      duration_s: 20
      seeds: [1, 2, 3, 4, 5, 6, 7, 8]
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
