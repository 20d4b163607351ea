# The paper's network comparison (its Table 1: Vision, VisionMotor, VisionGyro, VisionFF, VisionSNN) with
# the CPU recipe of issue 13 (recipes/cpu.yaml: warm-up to 3e-4, cosine to 5 %, clipping at 1, bfloat16
# where the CPU has it natively) instead of the paper's constant 1e-4, which the first recipe study
# showed to learn far less per CPU-hour (docs/training.md). Each network from scratch at quarter
# resolution on the same 30 minutes of west-arena flight (dataset_recipe_cpu_30min.yaml), the same
# training CPU time (30 CPU-minutes, calibrated per network, so a cheaper network gets more steps),
# best.pt selected on the pool's validation flights 1201-1204, then scored once on the held-out
# flights (dataset_heldout_quarter.yaml: 60 s of the unseen east arena over seeds 901-904, 20 s each of
# office, outdoor, poster), whole sequences without reset, against `fc` and `gt` labels.
# The cut scale (30 CPU-minutes from scratch, not the paper's convergence) is the same for every
# network: the table compares what each network learns in that budget. `vision`'s row is the same
# config, data and seed as the `cpu` row of recipe_cpu_next.yaml.
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_recipe_cpu_30min.yaml --out data/recipe_cpu_30min --workers 2
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_heldout_quarter.yaml --out data/heldout_quarter
#   python experiments/run_study.py experiments/studies/network_comparison_recipe_cpu.yaml --out studies/network_comparison_recipe_cpu [--only RUN ...]
# Rows `<network>_s1` and `_s2` repeat each network with training seeds 1 and 2 (same data), for the
# spread a finding needs (experiments/study_results.py: three seeds, ranges apart); run them with
# --only. A seed row takes the calibration of the row it repeats (run_study.py), so the two differ in
# the seed alone, not also in a measurement's noise (which sets max_steps and with it the schedule).
name: network_comparison_recipe_cpu
description: The paper's five networks from scratch with the CPU recipe, 30 CPU-minutes each on 30 minutes of west-arena flight, scored on the held-out flights.
base: ../configs/train_vision_recipe_next.yaml
budget:
  cpu_minutes: 30
  readings: [15, 30]
  validate_every_cpu_minutes: 5
runs:
  vision: {}
  vision_motor: {model: {name: vision_motor}}
  vision_gyro: {model: {name: vision_gyro}}
  vision_ff: {model: {name: vision_ff}}
  vision_snn: {model: {name: vision_snn}}
  vision_s1: {run: {seed: 1}}
  vision_motor_s1: {model: {name: vision_motor}, run: {seed: 1}}
  vision_gyro_s1: {model: {name: vision_gyro}, run: {seed: 1}}
  vision_ff_s1: {model: {name: vision_ff}, run: {seed: 1}}
  vision_snn_s1: {model: {name: vision_snn}, run: {seed: 1}}
  vision_s2: {run: {seed: 2}}
  vision_motor_s2: {model: {name: vision_motor}, run: {seed: 2}}
  vision_gyro_s2: {model: {name: vision_gyro}, run: {seed: 2}}
  vision_ff_s2: {model: {name: vision_ff}, run: {seed: 2}}
  vision_snn_s2: {model: {name: vision_snn}, run: {seed: 2}}
test:
  arena: ../../data/heldout_quarter/test_arena/*.h5
  office: ../../data/heldout_quarter/test_office/*.h5
  outdoor: ../../data/heldout_quarter/test_outdoor/*.h5
  poster: ../../data/heldout_quarter/test_poster/*.h5
threads: 1
labels: [fc, gt]
