"""``spiking-attitude fly --checkpoint C --scene S --duration SEC --out DIR``: the network in the loop.

The simulated drone holds its position on the network's roll, pitch, p and q (yaw, yaw rate, velocity
and position from the flight controller's estimator and the external sensor), at ``--rate-hz``
(default 200) with ``--delay-ms`` added; it starts on the flight controller's estimate and switches
at ``--switch-s``, resetting the rate integrator. Writes ``DIR/flight.json``, ``DIR/flight.npz`` and
the plots (``spiking_attitude.control.flight_report``). ``--estimator fc`` flies the flight
controller's estimate throughout (the baseline; no checkpoint needed). A flight that diverges ends
at that moment with ``stable: false`` and says when and why (exit status 0: the flight ran, the JSON
says how it went; ``--fail-unstable`` turns it into exit status 1).
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--checkpoint", default=None, help="checkpoint file or pretrained name (vision)")
    parser.add_argument("--scene", default="arena", help="arena, office, outdoor or poster")
    parser.add_argument("--duration", type=float, default=60.0, help="seconds of flight (60)")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--rate-hz", type=float, default=200.0, help="network estimates per second (200)")
    parser.add_argument("--delay-ms", type=float, default=0.0, help="delay added to every estimate (0)")
    parser.add_argument("--switch-s", type=float, default=3.0, help="switch to the network at (3 s)")
    parser.add_argument("--estimator", choices=("network", "fc"), default="network")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-tilt-deg", type=float, default=45.0, help="divergence: tilt limit (45)")
    parser.add_argument("--max-distance-m", type=float, default=3.0, help="divergence: distance limit (3)")
    parser.add_argument("--event-budget", type=int, default=None, help="most events per frame")
    parser.add_argument("--burst-policy", choices=("cap", "drop"), default="cap")
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    parser.add_argument("--fail-unstable", action="store_true", help="exit status 1 for an unstable flight")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from spiking_attitude.cli.outputs import output_folder
    from spiking_attitude.control import TorchStepper
    from spiking_attitude.control.closed_loop import ClosedLoopConfig, fly
    from spiking_attitude.control.flight_report import write_flight
    from spiking_attitude.errors import InputError
    from spiking_attitude.progress import bar
    from spiking_attitude.provenance import provenance

    output_folder(args.out)
    config = ClosedLoopConfig(
        scene=args.scene,
        duration_s=args.duration,
        rate_hz=args.rate_hz,
        delay_ms=args.delay_ms,
        switch_s=min(args.switch_s, args.duration / 2) if args.estimator == "fc" else args.switch_s,
        seed=args.seed,
        estimator=args.estimator,
        max_tilt_deg=args.max_tilt_deg,
        max_distance_m=args.max_distance_m,
        event_budget=args.event_budget,
        burst_policy=args.burst_policy,
    )
    stepper, options, name, checkpoint = None, {}, "fc", None
    if args.estimator == "network":
        if args.checkpoint is None:
            raise InputError(None, "--checkpoint", "a checkpoint or pretrained name for --estimator network")
        from spiking_attitude.train.checkpoint import build_model, origin, read_checkpoint

        record = read_checkpoint(args.checkpoint)
        model = build_model(record)
        options = dict(record["model"].get("options") or {})
        if args.threads is not None:
            import torch

            torch.set_num_threads(args.threads)
        stepper = TorchStepper(model)
        checkpoint = origin(record, name=str(args.checkpoint))
        name = f"network:{args.checkpoint}"
    progress = bar(config.duration_s, "s", f"fly {config.scene}", enabled=not args.no_progress)
    last = [0.0]

    def advance(t_us: int) -> None:
        progress.update(t_us / 1e6 - last[0])
        last[0] = t_us / 1e6

    try:
        result = fly(stepper, config, options, progress=advance)
    finally:
        progress.close()
    summary = write_flight(
        args.out,
        result,
        name,
        extra={"checkpoint": checkpoint, "model_options": options, "provenance": provenance()},
    )
    a = summary["after_switch"]
    state = "stable" if summary["stable"] else f"UNSTABLE ({summary['divergence']})"
    err = summary.get("network_error_vs_truth") or summary["fc_error_vs_truth"]
    lat = (summary.get("latency_ms") or {}).get("total") or {}
    print(
        f"{state}: flew {summary['flown_s']:.2f} of {config.duration_s:g} s; after the switch max |roll| "
        f"{a['max_abs_roll_deg']:.1f} deg, |pitch| {a['max_abs_pitch_deg']:.1f} deg, max distance "
        f"{a['max_distance_from_hold_m']:.2f} m; estimate error std attitude "
        f"{err['attitude']['std'] or 0:.2f} deg, rate {err['rate']['std'] or 0:.1f} deg/s; "
        f"latency p99 {lat.get('p99') or 0:.2f} ms; wrote {args.out}"
    )
    return 1 if (args.fail_unstable and not summary["stable"]) else 0
