"""Linear probes: how much attitude and rate a ridge regression reads from hand-made event features.

    python experiments/probe_cues.py data/arena_cpu/splits.yaml --train-files 8 --test-split test

For each feature family of ``spiking_attitude.analysis.cues`` (event density per cell; ON/OFF
arrangement, which shows the direction of motion) the probe is fitted on the first ``--train-files``
training flights, its ridge penalty chosen on ``--val-split`` (lowest weighted MSE, 10 on attitude as in
training), and scored on ``--test-split``, twice: on the frames as recorded, and with the
paper's polarity-flip augmentation applied to the training frames (ON and OFF swapped on a random half
of the 100-frame slices, labels kept). Prints the probe's RMSE over the mean-label predictor's per
output (roll, pitch, roll rate, pitch rate) and its correlation with the labels; ``--out F.json``
also writes them. Features are averaged causally over ``--average`` frames. One core, a few minutes.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from spiking_attitude.analysis.cues import (
    causal_mean,
    density_features,
    polarity_motion_features,
    ridge_probe,
)
from spiking_attitude.data import DataConfig, load_splits
from spiking_attitude.data.augment import flip_polarity
from spiking_attitude.data.sequence import SequenceFrames
from spiking_attitude.errors import InputError
from spiking_attitude.train.config import OptimSection

OUTPUTS = ("roll", "pitch", "roll_rate", "pitch_rate")
FAMILIES = {"density": density_features, "polarity_motion": polarity_motion_features}
PENALTIES = tuple(10.0**k for k in range(1, 7))
_PAPER = OptimSection()  # the paper's loss weights: 10 on attitude, 1 on rate
LOSS_WEIGHTS = np.array([_PAPER.attitude_weight] * 2 + [_PAPER.rate_weight] * 2)

Features = dict[str, tuple[np.ndarray, np.ndarray]]  # family -> (features, labels) of a split


def _val_loss(result) -> float:
    return float((LOSS_WEIGHTS * result.rmse**2).sum())


def _flip_slices(frames: np.ndarray, rng: np.random.Generator, config: DataConfig) -> np.ndarray:
    """The polarity flip as training draws it: per slice of ``slice_frames``, with its probability."""
    out = frames.copy()
    n = config.slice_frames
    for start in range(0, len(frames), n):
        if rng.random() < config.flip_polarity:
            out[start : start + n] = flip_polarity(out[start : start + n])
    return out


def _features(sequences, config: DataConfig, average: int, flip_rng=None) -> Features:
    """Every family's features of a split, each sequence read once; with ``flip_rng`` the frames
    are polarity-flipped first, as in training."""
    xs: dict[str, list[np.ndarray]] = {family: [] for family in FAMILIES}
    ys = []
    for seq in sequences:
        frames = seq.frames(0, len(seq))
        if flip_rng is not None:
            frames = _flip_slices(frames, flip_rng, config)
        for family, features in FAMILIES.items():
            xs[family].append(causal_mean(features(frames), average))
        ys.append(seq.labels(0, len(seq)))
    labels = np.vstack(ys)
    return {family: (np.vstack(x), labels) for family, x in xs.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("splits", help="a splits.yaml (as simulate-dataset writes it)")
    parser.add_argument("--train-files", type=int, default=8, help="first N training flights")
    parser.add_argument("--test-split", default="test")
    parser.add_argument("--resolution", default="quarter")
    parser.add_argument("--average", type=int, default=4, help="causal mean over this many frames")
    parser.add_argument("--val-split", default="val", help="chooses the ridge penalty")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None, help="write the figures as JSON")
    args = parser.parse_args(argv)
    try:
        splits = load_splits(args.splits)
        for name in ("train", args.val_split, args.test_split):
            if name not in splits:
                raise InputError(args.splits, name, "a split of that name", f"splits {sorted(splits)}")
        config = DataConfig(resolution=args.resolution)
        train = [SequenceFrames(s.path, config) for s in splits["train"][: args.train_files]]
        val = [SequenceFrames(s.path, config) for s in splits[args.val_split]]
        test = [SequenceFrames(s.path, config) for s in splits[args.test_split]]
    except InputError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2

    report = {"splits": str(args.splits), "train_files": len(train), "test_split": args.test_split}
    print(f"{'features':<16} {'polarity flip':<14} {'penalty':<8} " + " ".join(f"{o:>16}" for o in OUTPUTS))
    val_features = _features(val, config, args.average)
    test_features = _features(test, config, args.average)
    train_features = {
        0.0: _features(train, config, args.average),
        config.flip_polarity: _features(train, config, args.average, np.random.default_rng(args.seed)),
    }
    for family in FAMILIES:
        (val_x, val_y), (test_x, test_y) = val_features[family], test_features[family]
        for flip, features in train_features.items():
            train_x, train_y = features[family]
            penalty = min(PENALTIES, key=lambda p: _val_loss(ridge_probe(train_x, train_y, val_x, val_y, p)))
            result = ridge_probe(train_x, train_y, test_x, test_y, penalty)
            cells = [f"{r:.2f} (r={c:+.2f})" for r, c in zip(result.ratio, result.correlation)]
            print(f"{family:<16} {flip:<14} {penalty:<8.0e} " + " ".join(f"{c:>16}" for c in cells))
            report[f"{family}/flip_{flip}"] = {"penalty": penalty} | {
                o: {"ratio": float(r), "correlation": float(c)}
                for o, r, c in zip(OUTPUTS, result.ratio, result.correlation)
            }
    print("ratio = probe RMSE / mean-label RMSE on the test split; r = Pearson correlation with the label")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
