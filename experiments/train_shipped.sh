#!/usr/bin/env bash
# Reproduce the shipped pretrained estimators (spiking_attitude/pretrained/{vision,vision_snn,vision_gyro,speck}.pt)
# on a CPU: simulate each model's training dataset (the one its train_<name>_ship.yaml reads), train
# it (speck: train speck_ann and convert it), score it on the held-out test flights (dataset_heldout_quarter.yaml: the unseen east part of the arena,
# office, outdoor, poster; experiments/evaluate_heldout.py) and ship the checkpoint with its model card
# (the card's status line, which says how good it is, is written by hand: --status).
# Run from the repository root:  bash experiments/train_shipped.sh [name ...]
# Each model trains with one torch thread, so two can run side by side on a 2-core machine:
#   bash experiments/train_shipped.sh vision & bash experiments/train_shipped.sh vision_snn
set -euo pipefail
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 NUMBA_NUM_THREADS=1
names=("$@")
[ ${#names[@]} -eq 0 ] && names=(vision vision_snn vision_gyro speck)

dataset_of() {  # the dataset a training config reads (its bases merged): data/<dataset>/splits.yaml -> <dataset>
    python -c 'import pathlib, sys
from spiking_attitude.train import load_config
print(pathlib.Path(load_config(sys.argv[1], check_data_files=False).data["splits"]).parent.name)' "$1"
}

# Finished files are kept, so these are cheap when the datasets exist.
spiking-attitude simulate-dataset --config experiments/configs/dataset_heldout_quarter.yaml --out data/heldout_quarter --workers 2
for name in "${names[@]}"; do
    dataset=$(dataset_of "experiments/configs/train_${name}_ship.yaml")
    spiking-attitude simulate-dataset --config "experiments/configs/dataset_${dataset}.yaml" \
        --out "data/${dataset}" --workers 2
    # vision and vision_snn start from earlier shipped estimators (model.init: experiments/init/; each ship config says which)
    run="runs/${name}_ship"
    if [ -f "$run/last.pt" ]; then resume=(--resume); else resume=(); fi
    spiking-attitude train --config "experiments/configs/train_${name}_ship.yaml" --out "$run" "${resume[@]}"
    checkpoint="$run/best.pt" held="$run/heldout/${name}_ship"
    if [ "$name" = speck ]; then  # trained as speck_ann, shipped as its conversion (train_speck_ship.yaml)
        python experiments/speck_ann_convert.py "$run/best.pt" \
            --data $(ls "data/${dataset}/train/"*.h5 | sort | awk 'NR % 8 == 1') \
            --frames 48 --percentile 99.9 --spikes-at-percentile 16 --min-v 0 \
            --surrogate periodic_exponential --out "$run/converted.pt"
        checkpoint="$run/converted.pt" held="$run/heldout/converted"
    fi
    python experiments/evaluate_heldout.py "$checkpoint" --data data/heldout_quarter --out "$run/heldout" --no-progress
    python experiments/ship_pretrained.py "$checkpoint" --name "$name" --metrics "$held/test_arena/metrics.json" \
        --also "office=$held/test_office/metrics.json" --also "outdoor=$held/test_outdoor/metrics.json" \
        --also "poster=$held/test_poster/metrics.json"
done
