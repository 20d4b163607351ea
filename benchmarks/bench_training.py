"""Training throughput per variant on this machine, beside the model's FLOPs and the machine's peak.

    python benchmarks/bench_training.py                       # vision and vision_snn, quarter resolution
    python benchmarks/bench_training.py --variants vision vision_gyro --resolution half --rounds 5

One training step as ``spiking-attitude train`` runs it (batch 8, a window of 10 frames of the
paper's truncated BPTT, state carried and detached, weighted MSE, Adam, gradient clipping), one torch
thread, for each set-up measured side by side: ``fp32`` (contiguous NCHW), ``fp32+cl`` (channels-last
weights, ``run.channels_last``) and ``bf16+cl`` (bfloat16 autocast, ``run.amp``). Printed:
CPU ms per step (process time, which a shared machine inflates less than wall time), frames per
CPU-second, the ratio to the first set-up (``fp32``) of the same variant in the same run, the
GFLOP per CPU-second reached (3x the forward FLOPs of :func:`spiking_attitude.models.cost.step_flops`
per frame: forward, backward through activations and weights) against a dense 1024^3 matrix
product in the same dtype measured in the same run, so a reader sees how close training runs to what
the machine can do.

Design choices:
- The set-ups are interleaved round by round and the median round is reported: the machine is
  shared and its speed drifts. The CPU's bfloat16 support (AMX, AVX512-BF16) is printed first: without
  it ``bf16+cl`` is expected to be slower, which is why the CPU recipe says ``run.amp: auto``.
- Frames are Poisson counts (0.05 events per pixel per 5 ms): dense convolutions cost the same for
  any content.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_models import load, matmul_gflops, poisson_frames, training_step_fn

from spiking_attitude import models
from spiking_attitude.models.cost import step_flops
from spiking_attitude.train.precision import cpu_features

SETUPS = {
    "fp32": {"channels_last": False, "bf16": False},
    "fp32+cl": {"channels_last": True, "bf16": False},
    "bf16+cl": {"channels_last": True, "bf16": True},
}


def make_step(name: str, resolution: str, setup: dict, batch: int, window: int):
    torch.manual_seed(0)
    model = models.build(name, resolution=resolution).train()
    frames = poisson_frames((window, batch, *model.input_shape), seed=3)
    if setup["channels_last"]:
        model = model.to(memory_format=torch.channels_last)
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-4)
    labels = torch.randn(window, batch, 4) * 0.1
    aux = torch.randn(window, batch, model.aux_size) if model.aux_size else None
    train_window = training_step_fn(model, optimizer, bfloat16=setup["bf16"], clip_norm=1.0)
    state = [model.initial_state(batch)]

    def step() -> None:
        state[0] = train_window(frames, labels, aux, state[0])

    step()  # warm-up: oneDNN chooses its kernels on the first calls
    step()
    return model, step


def measure(
    name: str, resolution: str, rounds: int, per_round: int, batch: int, window: int, setups: list[str]
) -> dict:
    steps, model = {}, None
    for label in setups:
        setup = SETUPS[label]
        model, steps[label] = make_step(name, resolution, setup, batch, window)
    cpu: dict[str, list[float]] = {label: [] for label in steps}
    for _ in range(rounds):
        for label, step in steps.items():
            start = time.process_time()
            for _ in range(per_round):
                step()
            cpu[label].append((time.process_time() - start) / per_round)
    flops_per_frame = 3 * step_flops(model)
    frames = batch * window
    result = {"forward_gflop_per_frame": step_flops(model) / 1e9, "setups": {}}
    for label, values in cpu.items():
        seconds = statistics.median(values)
        result["setups"][label] = {
            "cpu_ms_per_step": seconds * 1e3,
            "frames_per_cpu_s": frames / seconds,
            "gflop_per_cpu_s": flops_per_frame * frames / seconds / 1e9,
        }
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", nargs="+", default=["vision", "vision_snn"])
    parser.add_argument("--resolution", default="quarter", choices=sorted(models.RESOLUTIONS))
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--steps-per-round", type=int, default=5)
    parser.add_argument("--batch", type=int, default=8)
    parser.add_argument("--window", type=int, default=10)
    parser.add_argument("--setups", nargs="+", default=list(SETUPS), choices=list(SETUPS))
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    features = cpu_features()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, load {load()}")
    print(f"cpu bfloat16 support: {features}; torch {torch.__version__}, one thread")
    dense = {"fp32": matmul_gflops(torch.float32)["cpu"]}
    if any(label.startswith("bf16") for label in args.setups):  # emulated bf16 takes minutes
        dense["bf16"] = matmul_gflops(torch.bfloat16, rounds=2, per_round=3)["cpu"]
    print("dense 1024^3 matrix product, GFLOP/cpu-s: " + ", ".join(f"{k} {v:.1f}" for k, v in dense.items()))
    report = {"cpu_features": features, "dense_gflop_per_cpu_s": dense, "variants": {}}
    header = (
        f"{'variant':<12} {'setup':<8} {'cpu ms/step':>11} {'frames/cpu-s':>12} {'vs fp32':>8} "
        f"{'GFLOP/cpu-s':>11} {'of dense':>8}"
    )
    print(header)
    for name in args.variants:
        result = measure(
            name, args.resolution, args.rounds, args.steps_per_round, args.batch, args.window, args.setups
        )
        report["variants"][name] = result
        base = result["setups"][args.setups[0]]["frames_per_cpu_s"]
        for label, figures in result["setups"].items():
            peak = dense["bf16" if label.startswith("bf16") else "fp32"]
            print(
                f"{name:<12} {label:<8} {figures['cpu_ms_per_step']:>11.0f} "
                f"{figures['frames_per_cpu_s']:>12.1f} "
                f"{figures['frames_per_cpu_s'] / base:>7.2f}x {figures['gflop_per_cpu_s']:>11.1f} "
                f"{figures['gflop_per_cpu_s'] / peak:>7.0%}"
            )
    print(f"load after: {load()}")
    if args.json:
        args.json.write_text(json.dumps(report, indent=2), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
