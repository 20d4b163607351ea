"""``flight.json`` and the plots of a closed-loop flight (``spiking-attitude fly``).

``summarise(result) -> dict`` is pure: stability, the extremes and the drift after the switch, the
errors of the network's estimates (and of the flight controller's, for comparison) against the true
state, the runtime's latency and deadlines. ``write_flight(out, result)`` writes ``flight.json``,
``flight.npz`` (the logs) and ``traces.png`` (through the switch), ``error_histograms.png`` (the paper's
Fig. 2: bias-subtracted errors, network vs truth after the switch) and ``trajectory.png``.

Design choices:
- Errors are the estimate at its frame's end against the true state at that instant: the estimation
  error the paper histograms. What the controller then flies on is that estimate ``delay`` later; the
  effect of delay shows in the flight figures (tilt, drift), not in the estimation error.
- Statistics per axis and pooled over roll and pitch (attitude) or p and q (rate): the signed mean
  (bias), the standard deviation, the 95th percentile of the absolute error and the share within the
  paper's +-3 deg and +-18 deg/s; the targets of issue 14 (200 Hz in the arena: stable, |roll| and
  |pitch| under 20 deg, within 1 m of the hold point) are evaluated where the flight is that case.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from spiking_attitude.control.closed_loop import FlightResult, config_dict
from spiking_attitude.evaluate.report import write_json

DEG = 180.0 / math.pi
PAPER_ATTITUDE_DEG = 3.0
PAPER_RATE_DPS = 18.0


def _stats(errors: np.ndarray, within: float) -> dict[str, Any]:
    e = np.asarray(errors, dtype=np.float64).reshape(-1)
    if e.size == 0:
        return {"n": 0, "mean": None, "std": None, "p95_abs": None, "within_paper_band": None}
    return {
        "n": int(e.size),
        "mean": float(e.mean()),
        "std": float(e.std()),
        "p95_abs": float(np.percentile(np.abs(e), 95)),
        "within_paper_band": float(np.mean(np.abs(e - e.mean()) <= within)),
    }


def truth_at(result: FlightResult, t_us: np.ndarray) -> np.ndarray:
    """True roll, pitch [rad], p, q [rad/s] at ``t_us`` (linear between 1 kHz samples)."""
    from spiking_attitude.geometry import euler_from_quat

    f = result.flight
    k = f.k + 1
    ts = np.arange(k) * f.tick_us
    att = euler_from_quat(f.log["quaternion"][:k])
    rate = f.log["body_rate"][:k]
    cols = [att[:, 0], att[:, 1], rate[:, 0], rate[:, 1]]
    return np.column_stack([np.interp(t_us, ts, c) for c in cols])


def error_block(estimate: np.ndarray, truth: np.ndarray) -> dict[str, Any]:
    err = (estimate - truth) * DEG
    return {
        "unit": "deg (attitude), deg/s (rate)",
        "attitude": _stats(err[:, :2], PAPER_ATTITUDE_DEG),
        "rate": _stats(err[:, 2:], PAPER_RATE_DPS),
        "roll": _stats(err[:, 0], PAPER_ATTITUDE_DEG),
        "pitch": _stats(err[:, 1], PAPER_ATTITUDE_DEG),
        "roll_rate": _stats(err[:, 2], PAPER_RATE_DPS),
        "pitch_rate": _stats(err[:, 3], PAPER_RATE_DPS),
    }


def _after_switch(result: FlightResult) -> tuple[int, int]:
    f = result.flight
    k0 = min(f.switch_tick, f.k) if result.config.estimator == "network" else 0
    return k0, f.k


def summarise(result: FlightResult, estimator_name: str) -> dict[str, Any]:
    from spiking_attitude.geometry import euler_from_quat

    cfg, f = result.config, result.flight
    k0, k1 = _after_switch(result)
    att = euler_from_quat(f.log["quaternion"][k0 : k1 + 1]) * DEG
    pos = f.log["position"][k0 : k1 + 1]
    dist = np.linalg.norm(pos - f.hold, axis=1)
    horizontal = np.linalg.norm(pos[:, :2] - f.hold[:2], axis=1)
    flown_s = f.k * f.dt
    out: dict[str, Any] = {
        "stable": bool(result.stable),
        "estimator": estimator_name,
        "rate_hz": cfg.rate_hz,
        "delay_ms": cfg.delay_ms,
        "duration_s": cfg.duration_s,
        "flown_s": flown_s,
        "scene": cfg.scene,
        "seed": cfg.seed,
        "switch_s": cfg.switch_s if cfg.estimator == "network" else None,
        "divergence": result.divergence(),
        "after_switch": {
            "seconds": (k1 - k0) * f.dt,
            "max_abs_roll_deg": float(np.abs(att[:, 0]).max()),
            "max_abs_pitch_deg": float(np.abs(att[:, 1]).max()),
            "max_distance_from_hold_m": float(dist.max()),
            "final_distance_from_hold_m": float(dist[-1]),
            "mean_distance_from_hold_m": float(dist.mean()),
            "max_horizontal_drift_m": float(horizontal.max()),
        },
        "hold_point_ned_m": f.hold.tolist(),
    }
    truth_fc = truth_at(result, np.arange(k0, k1) * f.tick_us)
    fc = np.column_stack([f.log["fc_attitude"][k0:k1, :2], f.log["fc_rate"][k0:k1, :2]])
    out["fc_error_vs_truth"] = error_block(fc, truth_fc)
    if result.estimates.shape[0]:
        t = result.estimates_t_end_us
        sel = (t >= k0 * f.tick_us) & (t <= k1 * f.tick_us)
        out["network_error_vs_truth"] = error_block(result.estimates[sel], truth_at(result, t[sel]))
        applied = result.applied_tick[result.applied_tick >= 0]
        lag = applied * f.tick_us - t[result.applied_tick >= 0]
        out["estimates"] = {
            "n": int(result.estimates.shape[0]),
            "applied": int(applied.size),
            "frame_end_to_controller_ms": {
                "min": float(lag.min() / 1e3) if lag.size else None,
                "max": float(lag.max() / 1e3) if lag.size else None,
            },
        }
    else:
        out["network_error_vs_truth"] = None
    if result.engine is not None:
        out["latency_ms"] = result.engine["latency_ms"]
        out["deadlines_missed"] = result.engine["deadlines_missed"]
        out["runtime"] = {k: v for k, v in result.engine.items() if k != "latency_ms"}
    else:
        out["latency_ms"] = None
        out["deadlines_missed"] = None
    a = out["after_switch"]
    out["targets"] = {
        "definition": "stable for the whole flight, |roll| and |pitch| under 20 deg and within 1 m of "
        "the hold point after the switch (issue 14: at 200 Hz in the arena, 60 s)",
        "met": bool(
            result.stable
            and a["max_abs_roll_deg"] < 20
            and a["max_abs_pitch_deg"] < 20
            and a["max_distance_from_hold_m"] < 1.0
        ),
        "paper_bands": f"+-{PAPER_ATTITUDE_DEG} deg, +-{PAPER_RATE_DPS} deg/s (bias subtracted)",
    }
    out["camera"] = result.camera
    out["wall_s"] = result.wall_s
    out["config"] = config_dict(cfg)
    return out


# ------------------------------------------------------------------------------------------ plots


def plot_traces(result: FlightResult, path: Path) -> Path:
    from spiking_attitude.evaluate.plots import _figure, _save
    from spiking_attitude.geometry import euler_from_quat

    f = result.flight
    k = f.k + 1
    t = np.arange(k) * f.dt
    truth = (
        np.column_stack([euler_from_quat(f.log["quaternion"][:k])[:, :2], f.log["body_rate"][:k, :2]]) * DEG
    )
    fc = np.column_stack([f.log["fc_attitude"][:k, :2], f.log["fc_rate"][:k, :2]]) * DEG
    used = f.log["used"][:k] * DEG
    fig, axes = _figure(4, 1, (11, 9))
    names = ("roll [deg]", "pitch [deg]", "roll rate p [deg/s]", "pitch rate q [deg/s]")
    for j in range(4):
        ax = axes[j, 0]
        ax.plot(t, truth[:, j], color="0.1", lw=1.0, label="true state")
        ax.plot(t, fc[:, j], color="tab:green", lw=0.7, alpha=0.8, label="flight controller estimate")
        if result.estimates.shape[0]:
            ax.plot(result.estimates_t_end_us * 1e-6, result.estimates[:, j] * DEG, color="tab:red", lw=0.7,
                    label="network estimate")  # fmt: skip
        ax.plot(t, used[:, j], color="tab:blue", lw=0.5, ls=":", label="flown on")
        if result.config.estimator == "network":
            ax.axvline(result.config.switch_s, color="k", ls="--", lw=0.8)
        ax.set_ylabel(names[j])
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="upper right", ncol=2)
    axes[-1, 0].set_xlabel("time [s] (dashed: switch to the network)")
    d = result.divergence()
    title = (
        "stable"
        if result.stable
        else f"diverged at {d['time_s']:.2f} s: {d['reason']}"
        if d
        else "ended early"
    )
    fig.suptitle(
        f"{result.config.scene}, {result.config.rate_hz:g} Hz, +{result.config.delay_ms:g} ms: {title}"
    )
    return _save(fig, path)


def plot_error_histograms(result: FlightResult, path: Path) -> Path | None:
    from spiking_attitude.evaluate.plots import _figure, _save

    if result.estimates.shape[0] == 0:
        return None
    f = result.flight
    k0, k1 = _after_switch(result)
    t = result.estimates_t_end_us
    sel = (t >= k0 * f.tick_us) & (t <= k1 * f.tick_us)
    if sel.sum() < 2:
        return None
    err = (result.estimates[sel] - truth_at(result, t[sel])) * DEG
    fig, axes = _figure(2, 2, (9, 6))
    names = (("roll", "deg", 3), ("pitch", "deg", 3), ("roll rate", "deg/s", 18), ("pitch rate", "deg/s", 18))
    for j, (name, unit, band) in enumerate(names):
        ax = axes[j // 2, j % 2]
        e = err[:, j] - err[:, j].mean()
        ax.hist(e, bins=60, color="tab:blue", alpha=0.8)
        ax.axvspan(-band, band, color="tab:orange", alpha=0.12, label=f"paper +-{band} {unit}")
        ax.set_xlabel(f"{name} error - bias [{unit}]")
        ax.set_title(f"{name}: bias {err[:, j].mean():+.2f}, std {e.std():.2f} {unit}", fontsize=9)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Network in the loop vs true state, bias subtracted (after the switch)")
    return _save(fig, path)


def plot_trajectory(result: FlightResult, path: Path) -> Path:
    from spiking_attitude.evaluate.plots import _figure, _save

    f = result.flight
    k = f.k + 1
    p = f.log["position"][:k] - f.hold
    t = np.arange(k) * f.dt
    fig, axes = _figure(1, 2, (11, 4.5))
    ax = axes[0, 0]
    ax.plot(p[:, 1], p[:, 0], lw=0.8)
    ax.plot([0], [0], "k+", ms=12, label="hold point")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax = axes[0, 1]
    for j, name in enumerate(("north", "east", "down")):
        ax.plot(t, p[:, j], lw=0.8, label=name)
    if result.config.estimator == "network":
        ax.axvline(result.config.switch_s, color="k", ls="--", lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("offset from hold point [m]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.suptitle("Trajectory")
    return _save(fig, path)


def write_flight(out: str | os.PathLike[str], result: FlightResult, estimator_name: str, extra=None) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary = summarise(result, estimator_name)
    if extra:
        summary.update(extra)
    files = [plot_traces(result, out / "traces.png"), plot_trajectory(result, out / "trajectory.png")]
    hist = plot_error_histograms(result, out / "error_histograms.png")
    if hist is not None:
        files.append(hist)
    f = result.flight
    k = f.k + 1
    tmp = out / f".flight.tmp{os.getpid()}.npz"
    try:
        np.savez_compressed(
            tmp,
            t_us=np.arange(k) * f.tick_us,
            **{name: values[:k] for name, values in f.log.items()},
            estimates_t_end_us=result.estimates_t_end_us,
            estimates=result.estimates,
            applied_tick=result.applied_tick,
        )
        os.replace(tmp, out / "flight.npz")
    finally:
        tmp.unlink(missing_ok=True)
    summary["files"] = [p.name for p in files] + ["flight.npz"]
    write_json(out / "flight.json", summary)
    return summary
