# The paper's field-of-view study at CPU scale: the whole 140 degree view against a centre crop (the
# paper's 160x120 of half resolution is 80x60 at quarter resolution), with and without memory. The paper
# found the whole view better where horizon-like cues exist (arena, office) and the crop better on the
# rotation-only poster, and the crop without memory poor everywhere.
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_arena_cpu.yaml --out data/arena_cpu --workers 2
#   python experiments/run_study.py experiments/studies/field_of_view_cpu.yaml --out studies/field_of_view_cpu
name: field_of_view_cpu
description: Whole view against a centre crop (80x60 at quarter resolution), with and without memory, 6000 steps each.
base: ../configs/train_vision_arena_cpu_lr1e-4.yaml
common:
  optim: {max_steps: 6000}
runs:
  full: {}
  crop: {model: {options: {crop: [80, 60]}}}
  full_ff: {model: {name: vision_ff}}
  crop_ff: {model: {name: vision_ff, options: {crop: [80, 60]}}}
test:
  arena: ../../data/arena_cpu/test/*.h5
  office: ../../data/arena_cpu/test_office/*.h5
  poster: ../../data/arena_cpu/test_poster/*.h5
threads: 1
