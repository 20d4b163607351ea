"""Two checks for a training that stays at the mean-label predictor: is it the data or the optimiser?

    python experiments/check_learnability.py data/ship_cpu/splits.yaml --model vision --steps 25

1. Alignment: over training batches served by ``spiking_attitude.data.make_train_loader`` (flips
   on, as in training), the Pearson correlation between the events per frame and the summed
   absolute roll and pitch rate of its label. Frames and labels that belong together correlate
   strongly (fast rotations make many events); a shift or a mix-up between sequences does not.
2. Capacity and gradients: the model trained on the first ``--batches`` batches (one slice of
   windows, state carried as in training) repeated ``--steps`` times, with the paper's loss. If
   the loss falls and the estimates correlate with the labels, gradients flow and the model can
   fit; a training that still learns nothing then fails to generalise, not to optimise.

Prints one line per check; reads only the train split.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from spiking_attitude import models
from spiking_attitude.data import DataConfig, load_splits
from spiking_attitude.data.sequence import SequenceFrames
from spiking_attitude.data.slices import make_train_loader
from spiking_attitude.train.config import OptimSection
from spiking_attitude.train.loop import detach_state
from spiking_attitude.train.loss import weighted_mse


def _correlation(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.corrcoef(a, b)[0, 1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("splits", help="a splits.yaml (as simulate-dataset writes it)")
    parser.add_argument("--model", default="vision")
    parser.add_argument("--resolution", default="quarter")
    parser.add_argument("--batches", type=int, default=10, help="windows to fit (10 = one slice)")
    parser.add_argument("--steps", type=int, default=25, help="passes over those windows")
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    torch.manual_seed(args.seed)

    train_specs = load_splits(args.splits)["train"]
    config = DataConfig(resolution=args.resolution)
    sequences = [SequenceFrames(spec.path, config) for spec in train_specs]
    loader, _ = make_train_loader(sequences, config, batch_size=8, seed=args.seed)
    events, rates, batches = [], [], []
    for i, batch in enumerate(loader):
        events.append(batch["frames"].sum((2, 3, 4)).numpy().ravel())
        rates.append(batch["labels"][..., 2:].abs().sum(-1).numpy().ravel())
        if i < args.batches:
            batches.append(batch)
        if i >= max(60, args.batches):
            break
    alignment = _correlation(np.concatenate(events), np.concatenate(rates))
    print(f"alignment: corr(events per frame, |p| + |q|) = {alignment:.2f} over {len(events)} batches")

    model = models.build(args.model, resolution=args.resolution)
    optimizer = torch.optim.Adam(model.parameters(), lr=args.lr)
    paper = OptimSection()  # the paper's loss weights: 10 on attitude, 1 on rate
    started = time.perf_counter()
    for step in range(args.steps):
        state, losses = None, []
        for batch in batches:
            if batch["reset"] or state is None:
                state = model.initial_state(batch["frames"].shape[1])
            estimate, state = model(batch["frames"], state)
            state = detach_state(state)
            loss = weighted_mse(estimate, batch["labels"], paper.attitude_weight, paper.rate_weight).loss
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            losses.append(loss.item())
        if step % 5 == 0 or step == args.steps - 1:
            est = estimate.detach().reshape(-1, 4).numpy()
            lab = batch["labels"].reshape(-1, 4).numpy()
            corr = [round(_correlation(est[:, k], lab[:, k]), 2) for k in range(4)]
            print(
                f"fit: pass {step} loss {np.mean(losses):.4f}, corr(estimate, label) roll/pitch/p/q "
                f"{corr}, {time.perf_counter() - started:.0f} s"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
