"""Fixed-budget comparisons: runs sized in CPU time, read at CPU-time marks, plotted against it.

A study with a ``budget`` section (``experiments/run_study.py``) gives every run the same CPU time
instead of the same number of steps: a recipe that makes a step three times cheaper (bfloat16,
channels-last) gets three times the steps. Before training, :func:`step_cpu_seconds` measures a
run's CPU time per step on a few real steps of its own config; the run's ``optim.max_steps`` and
``validation.every_steps`` follow from it. After training, :func:`readings` picks the validation
figures at the requested CPU-minutes from the run's ``metrics.csv`` (column ``cpu_s``: CPU time of
the training steps only, validation and checkpoints excluded), and :func:`plot_curves` draws
validation ratio against CPU-minutes, one line per run.

Design choices:
- **CPU time, not wall time**: the machines are shared (other trainings, tests), so wall time says
  how busy the machine was; the process's CPU time says what the run cost. It is measured with
  ``time.process_time`` (all threads of the process), so a 2-thread run pays for both threads.
- **Calibrated once, then fixed**: the measured seconds per step are written beside the run's
  config, and a resumed study reuses them, so a run's config (and with it its schedule) never
  changes between a stop and a resume. The run's real CPU time is what the readings use; a run that
  ran slower than calibrated is read at its marks all the same and its last reading says so.
- **Readings are the last validation at or before a mark** (5 % tolerance), never interpolated: a
  figure in the table is one the run really had.
"""

from __future__ import annotations

import json
import math
import tempfile
import time
from pathlib import Path
from typing import Any

READING_TOLERANCE = 1.05  # a validation up to 5 % past a mark counts as at the mark


def step_cpu_seconds(config, steps: int = 8, warmup: int = 2) -> float:
    """CPU seconds per optimiser step of ``config``, measured on ``steps`` real steps after ``warmup``."""
    import torch

    from spiking_attitude import models
    from spiking_attitude.train.data_setup import build_training_data
    from spiking_attitude.train.distributed import DistInfo
    from spiking_attitude.train.loop import Trainer
    from spiking_attitude.train.rng import capture_rng, restore_rng, seed_everything

    threads_before = torch.get_num_threads()
    rng_before = capture_rng()
    if config.run.threads is not None:
        torch.set_num_threads(config.run.threads)
    try:
        seed_everything(config.run.seed)
        model = models.build(config.model.name, **config.model.options)
        if config.run.channels_last:
            model = model.to(memory_format=torch.channels_last)
        info = DistInfo()
        data = build_training_data(config, info, expected_frame_shape=tuple(model.input_shape))
        with tempfile.TemporaryDirectory() as scratch:
            trainer = Trainer(config, Path(scratch), model, data, info, torch.device("cpu"), {}, None)
            started = None
            done = 0
            epoch = 0
            while done < warmup + steps:
                for batch in data.batches(epoch, 0):
                    if done == warmup:
                        started = time.process_time()
                    trainer.train_step(batch, False)
                    done += 1
                    if done == warmup + steps:
                        break
                epoch += 1
            return (time.process_time() - started) / steps
    finally:
        torch.set_num_threads(threads_before)
        restore_rng(rng_before)


def budget_overrides(seconds_per_step: float, cpu_minutes: float, validate_every_minutes: float) -> dict:
    """The config fields that give a run ``cpu_minutes`` of training, validated every so often."""
    max_steps = max(1, int(cpu_minutes * 60.0 / seconds_per_step))
    every = max(1, int(validate_every_minutes * 60.0 / seconds_per_step))
    return {"optim": {"max_steps": max_steps, "epochs": None}, "validation": {"every_steps": every}}


def read_calibration(path: Path) -> dict[str, Any] | None:
    return json.loads(path.read_text()) if path.is_file() else None


def validation_rows(run_dir: Path) -> list[dict[str, float]]:
    """The ``val`` rows of a run's metrics.csv as numbers (empty cells left out)."""
    from spiking_attitude.train.run_dir import read_csv_log

    path = run_dir / "metrics.csv"
    if not path.is_file():
        return []
    rows = []
    for row in read_csv_log(path):
        if row["kind"] != "val":
            continue
        rows.append({k: float(v) for k, v in row.items() if k != "kind" and v not in ("", None)})
    return rows


def train_throughput(run_dir: Path) -> dict[str, float] | None:
    """Frames per CPU second and CPU-minutes of training, from the run's last checkpoint."""
    import torch

    path = run_dir / "last.pt"
    if not path.is_file():
        return None
    progress = torch.load(path, weights_only=True, map_location="cpu")["progress"]
    cpu = float(progress.get("train_cpu_seconds") or 0.0)
    return {
        "steps": int(progress["step"]),
        "frames": int(progress["frames_seen"]),
        "cpu_minutes": cpu / 60.0,
        "wall_minutes": float(progress.get("train_seconds") or 0.0) / 60.0,
        "frames_per_cpu_s": progress["frames_seen"] / cpu if cpu > 0 else math.nan,
    }


def readings(rows: list[dict[str, float]], marks: list[float]) -> dict[str, dict[str, float] | None]:
    """For each mark (CPU-minutes): the last validation at or before it (None when there is none)."""
    out: dict[str, dict[str, float] | None] = {}
    for mark in marks:
        eligible = [r for r in rows if "cpu_s" in r and r["cpu_s"] <= mark * 60.0 * READING_TOLERANCE]
        if not eligible or eligible[-1]["cpu_s"] < mark * 60.0 * 0.75:
            out[_mark_key(mark)] = None  # the run did not get near this mark
            continue
        row = eligible[-1]
        out[_mark_key(mark)] = {
            "cpu_minutes": row["cpu_s"] / 60.0,
            "step": int(row["step"]),
            **{k: row[k] for k in _FIGURES if k in row},
        }
    return out


_FIGURES = (
    "attitude_ratio",
    "rate_ratio",
    "attitude_rmse_deg",
    "rate_rmse_dps",
    "attitude_masd_deg",
    "rate_masd_dps",
    "loss",
)


def ratio_pair(reading: dict[str, float]) -> str:
    """``att / rate``: a validation's attitude and rate ratios to the mean label, as the tables print them."""
    return f"{reading['attitude_ratio']:.2f} / {reading['rate_ratio']:.2f}"


def _mark_key(mark: float) -> str:
    return f"{mark:g}"


def curve(rows: list[dict[str, float]]) -> list[list[float]]:
    """``[cpu_minutes, attitude_ratio, rate_ratio]`` per validation that has the ratios."""
    return [
        [r["cpu_s"] / 60.0, r["attitude_ratio"], r["rate_ratio"]]
        for r in rows
        if "cpu_s" in r and "attitude_ratio" in r and "rate_ratio" in r
    ]


def plot_curves(curves: dict[str, list[list[float]]], path: Path, title: str) -> None:
    """Validation attitude and rate ratio against CPU-minutes, one line per run (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    drawn = [(name, points) for name, points in curves.items() if points]
    # Colour and line style vary together (10 colours x 3 styles), so that lines stay apart past the
    # default cycle's 10; the legend sits below both panels instead of over one of them.
    colours = plt.get_cmap("tab10").colors
    styles = ("-", "--", ":")
    panels_inches = 4.2
    legend_inches = 0.19 * ((len(drawn) + 1) // 2) + 0.1  # two columns of entries
    fig, axes = plt.subplots(1, 2, figsize=(11, panels_inches + legend_inches), sharex=True)
    for index, (name, points) in enumerate(drawn):
        look = {"color": colours[index % 10], "linestyle": styles[(index // 10) % 3], "marker": "."}
        x = [p[0] for p in points]
        axes[0].plot(x, [p[1] for p in points], label=name, **look)
        axes[1].plot(x, [p[2] for p in points], **look)
    for ax, what in zip(axes, ("attitude", "rate")):
        ax.axhline(1.0, color="grey", linestyle="--", linewidth=1)
        ax.set_xlabel("training CPU-minutes")
        ax.set_ylabel(f"validation {what} RMSE / mean label's")
        ax.set_title(f"{what}")
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    if drawn:
        fig.legend(fontsize=7, loc="lower center", ncol=2, frameon=False)
    fig.tight_layout(rect=(0, legend_inches / (panels_inches + legend_inches), 1, 1))
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    plt.close(fig)
    tmp.replace(path)
