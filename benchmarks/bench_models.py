"""Speed of the estimators on this machine: streaming step, training throughput, data-loading share.

    python benchmarks/bench_models.py            # about 15 minutes on 2 idle cores
    python benchmarks/bench_models.py --quick    # about 4 minutes: fewer repetitions, no torch.compile
    python benchmarks/bench_models.py --variants vision vision_snn --resolution quarter --json out.json

What it measures, per variant (half resolution unless ``--resolution``):

1. **Streaming step** at batch 1 (what a drone runs at 200 Hz): ms per step through
   :class:`spiking_attitude.models.StreamingEstimator` (eval, ``torch.inference_mode``) for the
   set-ups below, measured side by side, interleaved in rounds:
   ``fp32`` (contiguous NCHW), ``fp32+cl`` (channels-last weights, frames and state, the default),
   ``bf16+cl`` (bfloat16 autocast, ``precision="bfloat16"``) and, unless ``--quick`` or
   ``--no-compile``, the same two through ``torch.compile`` (``+c``, ``compile=True``). Also the
   GFLOP/s each reaches (FLOPs from :func:`spiking_attitude.models.cost.step_flops`: 2 per
   multiply-add of every convolution and linear layer, elementwise work not counted) beside the
   GFLOP/s of a dense 1024x1024 fp32 (and bf16) matrix product measured in the same run, and the
   largest deviation of the bf16 estimates from fp32 over a 200-frame sequence. ``ms`` is wall time,
   ``cpu ms`` the process CPU time per step (summed over threads), which a busy machine inflates less;
   ``GFLOP/s`` is per wall second, ``of dense`` compares FLOPs per CPU second with the dense product's.
2. **Training throughput**: frames per second of forward + backward + Adam step on batches of 8
   windows of 10 frames (the paper's truncated BPTT), state carried and detached between windows.
3. **Data wait share**: the share of a training step spent waiting for the next batch from
   ``spiking_attitude.data.make_train_loader`` on a synthetic recording (uniform random events at
   ``--event-rate``, written once to a temporary directory), for ``num_workers`` 0 and 2.

Design choices:
- The machine is shared, so the configurations are interleaved round by round and the median round
  is reported; the matrix product is measured in the same run so the ratio stays meaningful when
  absolute speed drifts. The load average before and after is printed.
- Frames are Poisson counts (0.05 events per pixel per 5 ms at half resolution); dense convolutions
  cost the same for any content, the spiking variant's spike pattern only changes elementwise work.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from contextlib import nullcontext
from pathlib import Path

import numpy as np
import torch

from spiking_attitude import models
from spiking_attitude.models.cost import step_flops
from spiking_attitude.models.streaming import StreamingEstimator

PAPER_VARIANTS = ("vision", "vision_motor", "vision_gyro", "vision_ff", "vision_snn")
EVENT_PROBABILITY = 0.05  # mean events per pixel and 5 ms frame at half resolution


def load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg()) if hasattr(os, "getloadavg") else "n/a"


def matmul_gflops(dtype: torch.dtype, size: int = 1024, rounds: int = 5, per_round: int = 10) -> dict:
    """GFLOP/s of a dense ``size``^3 product: per wall second and per CPU second (summed over threads)."""
    a = torch.randn(size, size).to(dtype)
    b = torch.randn(size, size).to(dtype)
    for _ in range(3):
        a @ b
    wall, cpu = [], []
    for _ in range(rounds):
        start, start_cpu = time.perf_counter(), time.process_time()
        for _ in range(per_round):
            a @ b
        wall.append((time.perf_counter() - start) / per_round)
        cpu.append((time.process_time() - start_cpu) / per_round)
    flop = 2 * size**3
    return {"wall": flop / statistics.median(wall) / 1e9, "cpu": flop / statistics.median(cpu) / 1e9}


def poisson_frames(shape: tuple[int, ...], seed: int) -> torch.Tensor:
    generator = torch.Generator().manual_seed(seed)
    return torch.poisson(torch.full(shape, EVENT_PROBABILITY), generator=generator)


# ----------------------------------------------------------------------------------------- streaming
SETUPS = {
    "fp32": {"channels_last": False, "precision": "float32"},
    "fp32+cl": {"channels_last": True, "precision": "float32"},
    "fp32+cl+c": {"channels_last": True, "precision": "float32", "compile": True},
    "bf16+cl": {"channels_last": True, "precision": "bfloat16"},
    "bf16+cl+c": {"channels_last": True, "precision": "bfloat16", "compile": True},
}


def streaming(name: str, resolution: str, rounds: int, per_round: int, setups: dict) -> dict:
    torch._dynamo.reset()  # compiled steps of earlier variants would count towards the recompile limit
    torch.manual_seed(0)
    model = models.build(name, resolution=resolution)
    frames = poisson_frames((per_round, 1, *model.input_shape), seed=1)
    aux = torch.randn(per_round, 1, model.aux_size) if model.aux_size else None
    runners: dict[str, Callable[[], None]] = {}
    for label, setup in setups.items():
        streamer = StreamingEstimator(model, **setup)

        def run(streamer: StreamingEstimator = streamer) -> None:
            for t in range(per_round):
                streamer(frames[t], None if aux is None else aux[t])

        run()  # warm-up: oneDNN picks its kernels, torch.compile compiles, on the first calls
        runners[label] = run
    wall: dict[str, list[float]] = {label: [] for label in runners}
    cpu: dict[str, list[float]] = {label: [] for label in runners}
    for _ in range(rounds):
        for label, run in runners.items():
            start, start_cpu = time.perf_counter(), time.process_time()
            run()
            wall[label].append((time.perf_counter() - start) / per_round * 1e3)
            cpu[label].append((time.process_time() - start_cpu) / per_round * 1e3)
    result = {
        "flops_per_step": step_flops(model),
        "ms": {k: statistics.median(v) for k, v in wall.items()},
        "cpu_ms": {k: statistics.median(v) for k, v in cpu.items()},
    }
    result["deviation_bf16"] = bf16_deviation(model, resolution)
    return result


def bf16_deviation(model: torch.nn.Module, resolution: str, n_frames: int = 200) -> dict:
    """Largest |bf16 - fp32| of the estimates over a sequence, in deg (attitude) and deg/s (rates)."""
    frames = poisson_frames((n_frames, 1, *model.input_shape), seed=2)
    aux = torch.randn(n_frames, 1, model.aux_size) if model.aux_size else None
    outputs = []
    for precision in ("float32", "bfloat16"):
        streamer = StreamingEstimator(model, precision=precision)
        outputs.append(
            torch.stack([streamer(frames[t], None if aux is None else aux[t]) for t in range(n_frames)])
        )
    difference = (outputs[1].float() - outputs[0]).abs().amax(dim=(0, 1)) * 180.0 / np.pi
    return {"attitude_deg": float(difference[:2].max()), "rate_dps": float(difference[2:].max())}


# ------------------------------------------------------------------------------------------ training
def training_step_fn(model, optimizer, bfloat16: bool = False, clip_norm: float | None = None):
    """One truncated-BPTT window: weighted MSE, Adam (optionally under CPU bfloat16 autocast and with
    the gradient norm clipped, as the CPU recipe trains); returns the detached next state."""

    def train_window(frames, labels, aux, state):
        with torch.autocast("cpu", dtype=torch.bfloat16) if bfloat16 else nullcontext():
            estimate, state = model(frames, state, aux=aux)
            error = (estimate.float() - labels) ** 2
            loss = 10.0 * error[..., :2].mean() + error[..., 2:].mean()
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if clip_norm is not None:
            torch.nn.utils.clip_grad_norm_(model.parameters(), clip_norm)
        optimizer.step()
        return type(state)(*(s.detach() for s in state))

    return train_window


def training(name: str, resolution: str, windows: int, batch: int = 8, window: int = 10) -> dict:
    torch.manual_seed(0)
    model = models.build(name, resolution=resolution).train()
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-4)
    train_window = training_step_fn(model, optimizer)
    frames = poisson_frames((window, batch, *model.input_shape), seed=3)
    labels = torch.randn(window, batch, 4) * 0.1
    aux = torch.randn(window, batch, model.aux_size) if model.aux_size else None
    state = train_window(frames, labels, aux, model.initial_state(batch))  # warm-up
    times = []
    for _ in range(windows):
        start = time.perf_counter()
        state = train_window(frames, labels, aux, state)
        times.append(time.perf_counter() - start)
    seconds = statistics.median(times)
    return {"s_per_window": seconds, "frames_per_s": batch * window / seconds}


# -------------------------------------------------------------------------------------- data share
def write_recording(path: Path, duration_s: float, event_rate: float, seed: int = 0) -> Path:
    """A half-resolution recording of uniform random events with smooth labels (our HDF5 schema)."""
    from spiking_attitude.events import DOWNWARD_MOUNT, EventArray, RecordingWriter, Stream

    rng = np.random.default_rng(seed)
    width, height = models.RESOLUTIONS["half"]
    duration_us = int(duration_s * 1e6)
    attrs = {
        "source": "synthetic",
        "scene": "uniform random events (benchmark)",
        "seed": seed,
        "sensor_width": 640,
        "sensor_height": 480,
        "subsample": 2,
        "camera_mount": np.asarray(DOWNWARD_MOUNT, dtype=np.float64),
        "duration_us": duration_us,
    }
    t_state = np.arange(0, duration_us + 1, 2000, dtype=np.int64)
    phase = 2 * np.pi * t_state * 1e-6
    attitude = np.column_stack([0.2 * np.sin(phase), 0.1 * np.cos(phase), np.zeros_like(phase)])
    rate = np.column_stack([0.4 * np.pi * np.cos(phase), -0.2 * np.pi * np.sin(phase), np.zeros_like(phase)])
    with RecordingWriter(path, width, height, attrs) as writer:
        second = 1_000_000
        for t0 in range(0, duration_us, second):
            n = int(event_rate * min(second, duration_us - t0) / 1e6)
            t = np.sort(rng.integers(t0, min(t0 + second, duration_us), n))
            x, y, p = rng.integers(0, width, n), rng.integers(0, height, n), rng.integers(0, 2, n)
            writer.append(EventArray.from_arrays(x, y, t, p, width, height))
        writer.set_state("fc/attitude", Stream(t_state, attitude, "rad"))
        writer.set_state("fc/rate", Stream(t_state, rate, "rad/s"))
    return path


def data_wait_share(name: str, path: Path, windows: int, num_workers: int, batch: int = 8) -> dict:
    """Share of wall time spent in ``next(loader)`` while training ``name`` on the loader's batches."""
    from spiking_attitude.data import DataConfig, SequenceFrames, make_train_loader

    config = DataConfig(resolution="half")
    loader, sampler = make_train_loader(
        [SequenceFrames(path, config)], config, batch_size=batch, seed=0, num_workers=num_workers
    )
    sampler.set_epoch(0)
    torch.manual_seed(0)
    model = models.build(name, resolution="half").train()
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-4)
    train_window = training_step_fn(model, optimizer)
    state = None
    waited = total = 0.0
    measured = 0
    iterator = iter(loader)
    start = time.perf_counter()
    for index in range(windows + 1):
        try:
            batch_data = next(iterator)
        except StopIteration:
            break
        got = time.perf_counter()
        if state is None or batch_data["reset"]:
            state = model.initial_state(batch)
        state = train_window(batch_data["frames"], batch_data["labels"], None, state)
        done = time.perf_counter()
        if index > 0:  # the first batch includes worker start-up
            waited += got - start
            total += done - start
            measured += 1
        start = time.perf_counter()
    del iterator
    return {
        "num_workers": num_workers,
        "windows": measured,
        "wait_share": waited / total if total else float("nan"),
    }


# ---------------------------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (about 3 minutes)")
    parser.add_argument("--variants", nargs="+", default=list(PAPER_VARIANTS), choices=models.available())
    parser.add_argument("--resolution", default="half", choices=tuple(models.RESOLUTIONS))
    parser.add_argument("--threads", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--event-rate", type=float, default=1e6, help="events/s of the synthetic recording")
    parser.add_argument(
        "--compile",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="include the torch.compile set-ups (+c; 15-30 s of compilation each); default: not with --quick",
    )
    parser.add_argument("--skip-training", action="store_true")
    parser.add_argument("--skip-data", action="store_true")
    parser.add_argument("--json", type=Path, help="also write the results to this JSON file")
    args = parser.parse_args(argv)

    torch.set_num_threads(args.threads)
    rounds, per_round, windows = (3, 20, 2) if args.quick else (7, 50, 5)
    compiled = (not args.quick) if args.compile is None else args.compile
    setups = {k: v for k, v in SETUPS.items() if compiled or not v.get("compile")}
    info = {
        "torch": torch.__version__,
        "cpu": platform.processor() or platform.machine(),
        "threads": torch.get_num_threads(),
        "resolution": args.resolution,
        "load_before": load(),
    }
    print(f"torch {info['torch']}, {info['threads']} threads, load average {info['load_before']}")
    dense = {"fp32": matmul_gflops(torch.float32), "bf16": matmul_gflops(torch.bfloat16)}
    print(
        f"dense 1024^3 matrix product: {dense['fp32']['wall']:.0f} GFLOP/s fp32, "
        f"{dense['bf16']['wall']:.0f} GFLOP/s bf16 (per CPU second: {dense['fp32']['cpu']:.0f}, "
        f"{dense['bf16']['cpu']:.0f})\n"
    )

    results: dict = {"info": info, "dense_gflops": dense, "variants": {}}
    print(f"streaming step, batch 1, {args.resolution} resolution (median of {rounds} rounds of {per_round})")
    print(
        f"{'variant':<13}{'set-up':<11}{'GFLOP':>7}{'ms':>9}{'cpu ms':>9}{'Hz':>7}{'GFLOP/s':>9}"
        f"{'of dense':>10}  200 Hz"
    )
    for name in args.variants:
        result = streaming(name, args.resolution, rounds, per_round, setups)
        gflop = result["flops_per_step"] / 1e9
        for k, setup in setups.items():
            ms = result["ms"][k]
            achieved = gflop / ms * 1e3
            # Share of the dense product's efficiency, both per CPU second (robust to a busy machine).
            reference = dense["bf16" if setup["precision"] == "bfloat16" else "fp32"]["cpu"]
            share = gflop / result["cpu_ms"][k] * 1e3 / reference
            print(
                f"{name:<13}{k:<11}{gflop:>7.3f}{ms:>9.2f}{result['cpu_ms'][k]:>9.2f}{1e3 / ms:>7.0f}"
                f"{achieved:>9.0f}{100 * share:>9.0f}%  {'yes' if ms <= 5.0 else 'no'}"
            )
        results["variants"][name] = {"streaming": result}
    print(
        "bf16 vs fp32, largest deviation over 200 frames: "
        + ", ".join(
            f"{n} {r['streaming']['deviation_bf16']['attitude_deg']:.3f} deg / "
            f"{r['streaming']['deviation_bf16']['rate_dps']:.2f} deg/s"
            for n, r in results["variants"].items()
        )
    )

    if not args.skip_training:
        print(f"\ntraining, batch 8 x 10 frames, forward+backward+Adam (median of {windows} windows)")
        for name in args.variants:
            result = training(name, args.resolution, windows)
            results["variants"][name]["training"] = result
            print(
                f"{name:<13}{result['frames_per_s']:>8.1f} frames/s ({result['s_per_window']:.2f} s/window)"
            )

    if not args.skip_data:
        duration = 5.0 if args.quick else 10.0
        print(
            f"\ndata wait share: vision at half resolution, synthetic recording {duration:.0f} s, "
            f"{args.event_rate:.0e} events/s"
        )
        with tempfile.TemporaryDirectory() as tmp:
            path = write_recording(Path(tmp) / "bench.h5", duration, args.event_rate)
            shares = [data_wait_share("vision", path, windows * 2, workers) for workers in (0, 2)]
        for share in shares:
            print(
                f"num_workers={share['num_workers']}: {100 * share['wait_share']:.1f} % of each training "
                f"step waiting for data ({share['windows']} windows)"
            )
        results["data_wait"] = shares

    info["load_after"] = load()
    print(f"\nload average after: {info['load_after']}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
