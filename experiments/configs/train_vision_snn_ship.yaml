# The shipped pretrained estimator `vision_snn` (spiking_attitude/pretrained/vision_snn.pt, second of
# 2026-12-25): train_vision_snn_warm_long3.yaml, as it ran. It starts from the `vision_snn` shipped
# earlier on 2026-12-25 (kept as experiments/init/vision_snn_2026-12-25.pt with its card; that one is
# train_vision_snn_warm_long2.yaml, itself a second 8000-step cycle after train_vision_snn_warm_long.yaml)
# and trains on with the CPU recipe (recipes/cpu.yaml: warm-up over 300 steps to a peak of 3e-4, cosine
# to 5 %, clipping at 1) for another 8000 steps on the first 30 minutes of arena flight of the recipe
# pool (dataset_recipe_cpu_30min.yaml, west part of the arena), quarter resolution (160x120, the whole
# field of view), one torch thread; the best validation checkpoint (step 7800). On an AMD EPYC with
# AVX512-BF16 (no AMX) `run.amp: auto` chooses bfloat16: 0.54 CPU-s per step beside a study on the
# other core, 73 CPU-minutes. The record: docs/log/2026-12-25-network-comparison.md.
# experiments/train_shipped.sh runs the whole pipeline (simulate, train, held-out evaluation, ship):
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_recipe_cpu_30min.yaml --out data/recipe_cpu_30min --workers 2
#   spiking-attitude train --config experiments/configs/train_vision_snn_ship.yaml --out runs/vision_snn_ship
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_heldout_quarter.yaml --out data/heldout_quarter
#   python experiments/evaluate_heldout.py runs/vision_snn_ship/best.pt --data data/heldout_quarter --out runs/vision_snn_ship/heldout
extends: train_vision_snn_warm_long3.yaml
