# The shipped pretrained estimator `speck` (spiking_attitude/pretrained/speck.pt, 2026-12-23) is made by
# ANN-to-SNN conversion, not trained as a spiking network (docs/speck.md, *ANN-to-SNN conversion*):
# this config trains `speck_ann` (speck's graph with ReLU, sum pooling and a batch norm after every
# convolution, no biases, the host reading c4's counts), and experiments/speck_ann_convert.py turns its
# best validation checkpoint into `speck` (per-layer weight normalisation at the 99.9th percentile,
# 16 spikes per step there, membrane floor 0; the batch norms folded into weights and a bias). It is
# speck_study/ann_long.yaml: the CPU recipe (recipes/cpu.yaml) for 12000 steps on the 30-minute
# west-arena pool (dataset_recipe_cpu_30min.yaml), quarter resolution, one torch thread, 46 CPU-minutes
# on an AMD EPYC (float32). experiments/train_shipped.sh speck runs the whole pipeline:
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_recipe_cpu_30min.yaml --out data/recipe_cpu_30min --workers 2
#   spiking-attitude train --config experiments/configs/train_speck_ship.yaml --out runs/speck_ship
#   python experiments/speck_ann_convert.py runs/speck_ship/best.pt --data <every 8th training flight> \
#       --frames 48 --percentile 99.9 --spikes-at-percentile 16 --min-v 0 --surrogate periodic_exponential \
#       --out runs/speck_ship/converted.pt
#   python experiments/evaluate_heldout.py runs/speck_ship/converted.pt --data data/heldout_quarter --out runs/speck_ship/heldout
# The `speck` shipped before (trained directly as a spiking network at lr 1e-3, at the mean label) is
# in the git history of this file and of spiking_attitude/pretrained/speck.pt (before the evening of 2026-12-23).
extends: speck_study/ann_long.yaml
