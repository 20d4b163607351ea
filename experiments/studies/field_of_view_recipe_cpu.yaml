# The paper's field-of-view study (its Fig. 5) with the CPU recipe of issue 13 (recipes/cpu.yaml), at the
# scale of network_comparison_recipe_cpu.yaml: the whole 140 degree view against a centre crop (the
# paper's 160x120 of half resolution is 80x60 at quarter resolution), with and without memory, each from
# scratch for 30 training CPU-minutes on the 30 minutes of west-arena flight, best.pt selected on the
# pool's validation flights, scored once on the held-out flights. The paper found the whole view
# better where horizon-like cues exist (arena, office, outdoor) and the crop better on the
# rotation-only poster, its error growing less from the training scene, and the crop without memory
# poor everywhere.
# `full` and `full_ff` are the configs of network_comparison_recipe_cpu.yaml's `vision` and `vision_ff`
# (same base, data, seed, budget): copying those run folders (and their calibration files) into this
# study's runs/ and configs/ makes them return at once, so only the two crop rows train. The same
# holds for `full_s1`/`full_s2` and `full_ff_s1`/`full_ff_s2` and that study's `vision_s1`/`vision_s2`
# and `vision_ff_s1`/`vision_ff_s2`. The `_s1`/`_s2` rows repeat every row with training seeds 1 and 2
# (same data), each taking the CPU-time calibration of the row it repeats.
#   python experiments/run_study.py experiments/studies/field_of_view_recipe_cpu.yaml --out studies/field_of_view_recipe_cpu [--only RUN ...]
name: field_of_view_recipe_cpu
description: Whole view against an 80x60 centre crop at quarter resolution, with and without memory, the CPU recipe, 30 CPU-minutes each, scored on the held-out flights.
base: ../configs/train_vision_recipe_next.yaml
budget:
  cpu_minutes: 30
  readings: [15, 30]
  validate_every_cpu_minutes: 5
runs:
  full: {}
  crop: {model: {options: {crop: [80, 60]}}}
  full_ff: {model: {name: vision_ff}}
  crop_ff: {model: {name: vision_ff, options: {crop: [80, 60]}}}
  full_s1: {run: {seed: 1}}
  crop_s1: {model: {options: {crop: [80, 60]}}, run: {seed: 1}}
  crop_ff_s1: {model: {name: vision_ff, options: {crop: [80, 60]}}, run: {seed: 1}}
  full_ff_s1: {model: {name: vision_ff}, run: {seed: 1}}
  full_s2: {run: {seed: 2}}
  crop_s2: {model: {options: {crop: [80, 60]}}, run: {seed: 2}}
  crop_ff_s2: {model: {name: vision_ff, options: {crop: [80, 60]}}, run: {seed: 2}}
  full_ff_s2: {model: {name: vision_ff}, run: {seed: 2}}
test:
  arena: ../../data/heldout_quarter/test_arena/*.h5
  office: ../../data/heldout_quarter/test_office/*.h5
  outdoor: ../../data/heldout_quarter/test_outdoor/*.h5
  poster: ../../data/heldout_quarter/test_poster/*.h5
threads: 1
labels: [fc, gt]
