# The paper's network comparison (its Table 1: Vision, VisionMotor, VisionGyro, VisionFF, VisionSNN) at
# CPU scale: each network with the recipe of train_vision_arena_cpu_lr1e-4.yaml (the paper's, at quarter
# resolution) for 6000 steps, evaluated on the unseen east of the arena and on the office and poster.
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_arena_cpu.yaml --out data/arena_cpu --workers 2
#   python experiments/run_study.py experiments/studies/network_comparison_cpu.yaml --out studies/network_comparison_cpu
# About 3 h per network on one core; rerun the command to continue after a stop.
name: network_comparison_cpu
description: The paper's five networks, its recipe at quarter resolution, 6000 steps each on dataset_arena_cpu.
base: ../configs/train_vision_arena_cpu_lr1e-4.yaml
common:
  optim: {max_steps: 6000}
runs:
  vision: {}
  vision_motor: {model: {name: vision_motor}}
  vision_gyro: {model: {name: vision_gyro}}
  vision_ff: {model: {name: vision_ff}}
  vision_snn: {model: {name: vision_snn}}
test:
  arena: ../../data/arena_cpu/test/*.h5
  office: ../../data/arena_cpu/test_office/*.h5
  poster: ../../data/arena_cpu/test_poster/*.h5
threads: 1
labels: [fc, gt]
