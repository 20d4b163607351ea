"""What ``spiking-attitude estimate`` writes: CSV, HDF5, a JSON summary and PNG plots.

For ``--out BASE.csv`` (or ``BASE.h5``, or ``BASE``): ``BASE.csv``, ``BASE.h5``, ``BASE.json``,
``BASE_traces.png`` and, with a gyro, ``BASE_gyro.png``.

- CSV columns ``t_s, roll_rad, pitch_rad, p_rad_s, q_rad_s, n_events, dropped``; one row per frame, at
  the frame's end time on the recording's clock (0 = the recording's first sample).
- HDF5 ``/estimates/t`` (int64 us), ``/estimates/attitude`` (float32 (N, 2) roll, pitch rad),
  ``/estimates/rate`` (float32 (N, 2) p, q rad/s), ``/estimates/n_events``, ``/estimates/dropped``,
  ``/latency_ms`` ((N, 3) accumulate, infer, total); attributes: units, the JSON summary.
- JSON: the recording, the checkpoint, the geometry adaptation, the engine's latency percentiles,
  missed deadlines and bursts, and the gyro comparison with its axes and rotations.

Design choice: every file is written to a temporary name and renamed (no truncated output after an
interruption); degrees appear only in the plots and the summary, the data files keep SI units as the
recordings do.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from spiking_attitude.control.estimate import EstimateRun
from spiking_attitude.evaluate.report import write_json

DEG = 180.0 / np.pi


def output_base(out: str | os.PathLike[str]) -> Path:
    out = Path(out)
    return out.with_suffix("") if out.suffix.lower() in (".csv", ".h5", ".hdf5", ".json") else out


def _atomic(path: Path):
    return path.with_name(f".{path.name}.tmp{os.getpid()}")


def write_csv(path: Path, run: EstimateRun) -> Path:
    tmp = _atomic(path)
    data = np.column_stack([run.t_end_us * 1e-6, run.values, run.n_events, run.dropped.astype(int)])
    try:
        np.savetxt(
            tmp,
            data,
            delimiter=",",
            fmt=["%.6f", "%.7g", "%.7g", "%.7g", "%.7g", "%d", "%d"],
            header="t_s,roll_rad,pitch_rad,p_rad_s,q_rad_s,n_events,dropped",
            comments="",
        )
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def write_h5(path: Path, run: EstimateRun, summary: dict[str, Any]) -> Path:
    import h5py

    tmp = _atomic(path)
    try:
        with h5py.File(tmp, "w") as f:
            g = f.create_group("estimates")
            g.create_dataset("t", data=run.t_end_us.astype(np.int64))
            g.create_dataset("attitude", data=run.values[:, :2].astype(np.float32)).attrs["unit"] = "rad"
            g.create_dataset("rate", data=run.values[:, 2:].astype(np.float32)).attrs["unit"] = "rad/s"
            g.create_dataset("n_events", data=run.n_events)
            g.create_dataset("dropped", data=run.dropped.astype(np.int8))
            f.create_dataset("latency_ms", data=run.latency_ms.astype(np.float32))
            g.attrs["columns"] = (
                "attitude: roll, pitch (FRD body, rad); rate: p, q (rad/s); t: frame end [us]"
            )
            f.attrs["summary"] = json.dumps(summary, default=str)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def plot_estimates(path: Path, run: EstimateRun, title: str) -> Path:
    from spiking_attitude.evaluate.plots import _figure, _save

    t = run.t_end_us * 1e-6
    fig, axes = _figure(3, 1, (10, 7))
    names = (("roll", "deg"), ("pitch", "deg"), ("roll rate p", "deg/s"), ("pitch rate q", "deg/s"))
    for k in range(2):
        axes[0, 0].plot(t, run.values[:, k] * DEG, lw=0.8, label=names[k][0])
        axes[1, 0].plot(t, run.values[:, k + 2] * DEG, lw=0.8, label=names[k + 2][0])
    axes[0, 0].set_ylabel("attitude [deg]")
    axes[1, 0].set_ylabel("rate [deg/s]")
    axes[2, 0].plot(t, run.n_events, lw=0.8, color="0.3")
    axes[2, 0].set_ylabel("events / frame")
    axes[2, 0].set_xlabel("time [s]")
    for ax in axes[:, 0]:
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[1, 0].legend(fontsize=8)
    fig.suptitle(title)
    return _save(fig, path)


def plot_gyro(path: Path, arrays: dict[str, np.ndarray], metrics: dict[str, Any]) -> Path:
    from spiking_attitude.evaluate.plots import _figure, _save

    t = arrays["t_end_us"] * 1e-6
    fig, axes = _figure(2, 1, (10, 6))
    for j, name in enumerate(("camera_x", "camera_y")):
        ax = axes[j, 0]
        ax.plot(t, arrays["gyro_cam"][:, j] * DEG, color="0.2", lw=1.0, label="gyro (camera frame)")
        ax.plot(t, arrays["estimate_cam"][:, j] * DEG, color="tab:red", lw=0.8, label="network")
        m = metrics["axes"][name]
        rmse = "n/a" if m["rmse_dps"] is None else f"{m['rmse_dps']:.2f}"
        ax.set_title(f"{name} rate: RMSE {rmse} deg/s", fontsize=9)
        ax.set_ylabel("deg/s")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[1, 0].set_xlabel("time [s]")
    fig.suptitle("Rates in the camera frame: network vs IMU gyro")
    return _save(fig, path)


def write_outputs(
    out: str | os.PathLike[str],
    run: EstimateRun,
    summary: dict[str, Any],
    gyro: tuple[dict[str, Any], dict[str, np.ndarray]] | None,
    title: str,
) -> dict[str, Path]:
    base = output_base(out)
    base.parent.mkdir(parents=True, exist_ok=True)
    files = {
        "csv": write_csv(base.with_name(base.name + ".csv"), run),
        "h5": write_h5(base.with_name(base.name + ".h5"), run, summary),
        "traces": plot_estimates(base.with_name(base.name + "_traces.png"), run, title),
    }
    if gyro is not None and gyro[1]["t_end_us"].size:
        files["gyro"] = plot_gyro(base.with_name(base.name + "_gyro.png"), *reversed(gyro))
    summary = {**summary, "files": {k: p.name for k, p in files.items()}}
    files["json"] = write_json(base.with_name(base.name + ".json"), summary)
    return files
