# The shipped pretrained estimator `vision` (spiking_attitude/pretrained/vision.pt): the best validation checkpoint
# (step 7600) of train_vision_arena_cpu_lr1e-4.yaml, which was stopped by hand after 8254 steps (4 h 22 min on one core of
# this 2-core machine, shared with other work; stopped at 2282, 6020 and 6264 and continued with --resume). This file
# extends that config with max_steps: 8254, so a
# run of it ends where the shipped one stopped (the learning rate is constant and a run is exactly
# resumable, so max_steps changes nothing before its end). experiments/train_shipped.sh runs all of:
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_arena_cpu.yaml --out data/arena_cpu --workers 2
#   spiking-attitude train --config experiments/configs/train_vision_ship.yaml --out runs/vision_ship
#   spiking-attitude evaluate --checkpoint runs/vision_ship/best.pt --data data/arena_cpu/test/*.h5 --out runs/vision_ship/eval
#   python experiments/ship_pretrained.py runs/vision_ship --name vision --metrics runs/vision_ship/eval/metrics.json
# (its data paths are relative to it: data/arena_cpu at the repository root).
#
# The paper's recipe and learning rate (1e-4); the one deviation is quarter resolution (160x120, the
# whole field of view) instead of half. The paper's scale: train_vision_paper.yaml.
extends: train_vision_arena_cpu_lr1e-4.yaml
optim:
  max_steps: 8254
