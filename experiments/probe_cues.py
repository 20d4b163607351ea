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
from spiking_attitude.data.sequence import SequenceFrames
from spiking_attitude.errors import InputError

OUTPUTS = ("roll", "pitch", "roll_rate", "pitch_rate")
FAMILIES = {"density": density_features, "polarity_motion": polarity_motion_features}
SLICE_FRAMES = 100  # the polarity flip is drawn per training slice, as in training
PENALTIES = tuple(10.0**k for k in range(1, 7))
LOSS_WEIGHTS = np.array([10.0, 10.0, 1.0, 1.0])  # the paper's: 10 on attitude


def _val_loss(result) -> float:
    return float((LOSS_WEIGHTS * result.rmse**2).sum())


def _flip_slices(frames: np.ndarray, rng: np.random.Generator, share: float) -> np.ndarray:
    out = frames.copy()
    for start in range(0, len(frames), SLICE_FRAMES):
        if rng.random() < share:
            out[start : start + SLICE_FRAMES] = out[start : start + SLICE_FRAMES, ::-1]
    return out


def _features(sequences, family, average: int, flip: float, rng) -> tuple[np.ndarray, np.ndarray]:
    xs, ys = [], []
    for seq in sequences:
        frames = seq.frames(0, len(seq))
        if flip > 0:
            frames = _flip_slices(frames, rng, flip)
        xs.append(causal_mean(FAMILIES[family](frames), average))
        ys.append(seq.labels(0, len(seq)))
    return np.vstack(xs), np.vstack(ys)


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
    for family in FAMILIES:
        val_x, val_y = _features(val, family, args.average, 0.0, None)
        test_x, test_y = _features(test, family, args.average, 0.0, None)
        for flip in (0.0, 0.5):
            rng = np.random.default_rng(args.seed)
            train_x, train_y = _features(train, family, args.average, flip, rng)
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
