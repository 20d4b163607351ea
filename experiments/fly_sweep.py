"""Network-in-the-loop hover over scenes, estimate rates and added delays: one table.

    python experiments/fly_sweep.py --checkpoint vision --out studies/fly_sweep --duration 60

For every scene x rate x delay (default: arena, office, outdoor x 100, 200, 500 Hz x 0, 5, 20 ms), runs
``spiking-attitude fly`` into ``OUT/<scene>_<rate>hz_<delay>ms/`` and writes ``OUT/fly_sweep.md`` and
``OUT/fly_sweep.json``: stable or when and why not, max |roll| and |pitch|, max distance from the hold
point, the network's attitude and rate error against the true state (bias, std, share within the
paper's +-3 deg and +-18 deg/s), the model step's CPU time (p50), the runtime's total wall-clock
latency p99 and missed deadlines, and the wall time. The flight controller's own estimate
(``--estimator fc``) is flown once per scene as the baseline row.

Design choices:
- One command, rerun on a new checkpoint: a finished flight (its ``flight.json``) is kept when the
  checkpoint's SHA-256, the duration and the seed match, so a rerun after a new ``vision`` is shipped
  flies everything again, and a rerun of the same one only the missing flights.
- ``--max-wall-s`` stops starting flights after that much wall time (the table then lists those
  flown; rerun to complete it), so a sweep fits a loaded machine's time slot.
- Flights run one after the other in this process's CPU share (``--threads`` torch threads).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from spiking_attitude.errors import InputError
from spiking_attitude.train.run_dir import write_text_atomic


def checkpoint_sha(checkpoint: str) -> str:
    from spiking_attitude.train.checkpoint import read_checkpoint

    path = Path(read_checkpoint(checkpoint)["_path"])
    return hashlib.sha256(path.read_bytes()).hexdigest()


def flight_dir(out: Path, scene: str, rate: float, delay: float, estimator: str) -> Path:
    if estimator == "fc":
        return out / f"{scene}_fc"
    return out / f"{scene}_{rate:g}hz_{delay:g}ms"


def is_done(path: Path, sha: str | None, duration: float, seed: int) -> bool:
    try:
        summary = json.loads((path / "flight.json").read_text())
    except (OSError, ValueError):
        return False
    ckpt = summary.get("checkpoint") or {}
    same_ckpt = sha is None or ckpt.get("sha256") == sha
    return same_ckpt and summary.get("duration_s") == duration and summary.get("seed") == seed


def fly_command(args, scene: str, rate: float, delay: float, estimator: str, path: Path) -> list[str]:
    cmd = [sys.executable, "-m", "spiking_attitude.cli.main", "fly", "--scene", scene, "--duration",
           str(args.duration), "--out", str(path), "--seed", str(args.seed), "--no-progress"]  # fmt: skip
    if estimator == "fc":
        return [*cmd, "--estimator", "fc"]
    cmd += ["--checkpoint", args.checkpoint, "--rate-hz", f"{rate:g}", "--delay-ms", f"{delay:g}"]
    if args.switch_s is not None:
        cmd += ["--switch-s", str(args.switch_s)]
    if args.threads is not None:
        cmd += ["--threads", str(args.threads)]
    return cmd


def row(summary: dict[str, Any]) -> list[str]:
    def num(value, fmt: str) -> str:
        return "-" if value is None else format(value, fmt)

    a = summary["after_switch"]
    err = summary.get("network_error_vs_truth") or summary["fc_error_vs_truth"]
    d = summary.get("divergence")
    stable = "yes" if summary["stable"] else f"no: {d['reason']} at {d['time_s']:.2f} s" if d else "no"
    lat = ((summary.get("latency_ms") or {}).get("total")) or {}
    cpu = ((summary.get("latency_ms") or {}).get("infer_cpu")) or {}
    est = summary["estimator"]
    return [
        summary["scene"],
        "fc (baseline)" if est == "fc" else f"{summary['rate_hz']:g}",
        "-" if est == "fc" else f"{summary['delay_ms']:g}",
        f"{summary['flown_s']:.1f}/{summary['duration_s']:g}",
        stable,
        f"{a['max_abs_roll_deg']:.1f} / {a['max_abs_pitch_deg']:.1f}",
        f"{a['max_distance_from_hold_m']:.2f}",
        f"{num(err['attitude']['mean'], '+.2f')} / {num(err['attitude']['std'], '.2f')} / "
        f"{num(err['attitude']['within_paper_band'], '.0%')}",
        f"{num(err['rate']['mean'], '+.1f')} / {num(err['rate']['std'], '.1f')} / "
        f"{num(err['rate']['within_paper_band'], '.0%')}",
        num(cpu.get("p50"), ".2f"),
        num(lat.get("p99"), ".2f"),
        num(summary.get("deadlines_missed"), "d"),
        f"{summary['wall_s']:.0f}",
    ]


HEADER = [
    "scene",
    "rate [Hz]",
    "delay [ms]",
    "flown [s]",
    "stable",
    "max abs roll / pitch [deg]",
    "max distance [m]",
    "attitude error bias / std [deg] / within +-3",
    "rate error bias / std [deg/s] / within +-18",
    "model step CPU p50 [ms]",
    "latency p99 [ms]",
    "deadlines missed",
    "wall [s]",
]


def table(summaries: list[dict[str, Any]]) -> str:
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    lines += ["| " + " | ".join(row(s)) + " |" for s in summaries]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", default="vision", help="checkpoint file or pretrained name (vision)")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--duration", type=float, default=60.0, help="seconds per flight (60)")
    parser.add_argument("--scenes", nargs="+", default=["arena", "office", "outdoor"])
    parser.add_argument("--rates", nargs="+", type=float, default=[200.0, 100.0, 500.0])
    parser.add_argument("--delays", nargs="+", type=float, default=[0.0, 5.0, 20.0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--switch-s", type=float, default=None, help="switch time (fly's default 3 s)")
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--no-baseline", action="store_true", help="skip the fc baseline rows")
    parser.add_argument("--max-wall-s", type=float, default=None, help="start no flight after this wall time")
    args = parser.parse_args(argv)
    if args.duration <= 0:
        raise InputError(None, "--duration", "a positive number of seconds", str(args.duration))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sha = checkpoint_sha(args.checkpoint)
    plan = []
    for scene in args.scenes:
        if not args.no_baseline:
            plan.append((scene, 0.0, 0.0, "fc"))
        plan += [(scene, r, d, "network") for r in args.rates for d in args.delays]
    started = time.perf_counter()
    summaries = []
    for scene, rate, delay, estimator in plan:
        path = flight_dir(out, scene, rate, delay, estimator)
        if not is_done(path, None if estimator == "fc" else sha, args.duration, args.seed):
            if args.max_wall_s is not None and time.perf_counter() - started > args.max_wall_s:
                print(f"skipped {path.name}: --max-wall-s reached", file=sys.stderr)
                continue
            cmd = fly_command(args, scene, rate, delay, estimator, path)
            print(" ".join(cmd[2:]), file=sys.stderr)
            subprocess.run(cmd, check=True)
        summaries.append(json.loads((path / "flight.json").read_text()))
    text = (
        f"Network-in-the-loop hover, checkpoint `{args.checkpoint}` (sha256 {sha[:12]}), {args.duration:g} s "
        f"flights, seed {args.seed}. Errors: network estimate at its frame end vs the true state, after the "
        "switch; 'within' is the share of bias-subtracted errors inside the paper's bands.\n\n"
        + table(summaries)
    )
    write_text_atomic(out / "fly_sweep.md", text)
    write_text_atomic(
        out / "fly_sweep.json", json.dumps({"checkpoint_sha256": sha, "flights": summaries}, indent=2)
    )
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
