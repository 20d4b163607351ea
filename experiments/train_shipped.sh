#!/usr/bin/env bash
# Reproduce the shipped pretrained estimators (spiking_attitude/pretrained/{vision,vision_snn,speck}.pt)
# on a CPU: simulate each model's dataset (vision, vision_snn: dataset_arena_cpu.yaml; speck:
# dataset_ship_cpu.yaml), train it with its train_<name>_ship.yaml, evaluate on the unseen arena test
# flights (and the office and poster flights), and ship the checkpoint with its model card (the status
# line of the card, which says how good it is, is written by hand: --status).
# Run from the repository root:  bash experiments/train_shipped.sh [name ...]
# Each model trains with one torch thread, so two can run side by side on a 2-core machine:
#   bash experiments/train_shipped.sh vision & bash experiments/train_shipped.sh vision_snn
set -euo pipefail
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 NUMBA_NUM_THREADS=1
names=("$@")
[ ${#names[@]} -eq 0 ] && names=(vision vision_snn speck)

dataset_of() {  # the dataset a training config reads (its bases merged): data/<dataset>/splits.yaml -> <dataset>
    python -c 'import pathlib, sys
from spiking_attitude.train import load_config
print(pathlib.Path(load_config(sys.argv[1], check_data_files=False).data["splits"]).parent.name)' "$1"
}

for name in "${names[@]}"; do
    dataset=$(dataset_of "experiments/configs/train_${name}_ship.yaml")
    # Finished files are kept, so this is cheap when the dataset exists.
    spiking-attitude simulate-dataset --config "experiments/configs/dataset_${dataset}.yaml" \
        --out "data/${dataset}" --workers 2
    run="runs/${name}_ship"
    if [ -f "$run/last.pt" ]; then resume=(--resume); else resume=(); fi
    spiking-attitude train --config "experiments/configs/train_${name}_ship.yaml" --out "$run" "${resume[@]}"
    for split in test test_office test_poster; do  # -> eval, eval_office, eval_poster
        spiking-attitude evaluate --checkpoint "$run/best.pt" --data data/${dataset}/${split}/*.h5 \
            --out "$run/eval${split#test}" --threads 1 --no-progress
    done
    python experiments/ship_pretrained.py "$run" --name "$name" --metrics "$run/eval/metrics.json" \
        --also "office=$run/eval_office/metrics.json" --also "poster=$run/eval_poster/metrics.json"
done
