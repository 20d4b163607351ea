"""``spiking-attitude analyze --checkpoint C [C ...] --data F.h5 --out DIR``.

Runs each checkpoint over the recording (from a reset, no reset inside) with the activity recorder
and writes ``DIR/analysis.json`` (blocks ``firing``, ``synops``, ``energy``, ``source`` and one
``runs`` entry per checkpoint) and PNG figures: ``firing_rates.png``, ``neuron_rates_<run>.png``,
``energy_per_estimate.png``. Whether Speck can run a model is decided by ``deployment.speck`` (when
the ``speck`` extra's dependencies are importable; the check itself needs neither sinabs nor samna).
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--checkpoint", required=True, nargs="+", help="checkpoint files, or pretrained names (vision speck)"
    )
    parser.add_argument("--data", required=True, help="sequence file (.h5)")
    parser.add_argument("--out", required=True, help="output folder for analysis.json and the figures")
    parser.add_argument(
        "--max-frames", type=int, default=2000, help="frames analysed from the start (default 2000 = 10 s)"
    )
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _chip_check():
    """``model -> bool`` from deployment.speck, or None when it cannot be imported here."""
    try:
        from deployment.speck import check_model
    except ImportError:
        return None
    return lambda model: not check_model(model)


def run(args: argparse.Namespace) -> int:
    import torch

    from spiking_attitude.analysis.run import analyze_checkpoints
    from spiking_attitude.cli.outputs import output_folder
    from spiking_attitude.errors import InputError

    output_folder(args.out)
    if args.max_frames is not None and args.max_frames < 1:
        raise InputError(None, "--max-frames", "a positive integer", str(args.max_frames))
    if args.threads is not None and args.threads < 1:
        raise InputError(None, "--threads", "a positive integer", str(args.threads))
    threads_before = torch.get_num_threads()
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    try:
        document = analyze_checkpoints(
            args.checkpoint,
            args.data,
            args.out,
            args.max_frames,
            _chip_check(),
            progress=not args.no_progress,
        )
    finally:
        torch.set_num_threads(threads_before)
    for row in document["energy"]["rows"][: len(document["runs"])]:
        speck = ""
        if row["speck_low_uJ"] is not None:
            speck = f", Speck {row['speck_low_uJ']:.1f}-{row['speck_high_uJ']:.1f} uJ (estimate)"
        print(
            f"{row['variant']}: {row['dense_45nm_uJ']:.1f} uJ dense / {row['event_45nm_uJ']:.1f} uJ "
            f"event-driven per estimate at 45 nm (arithmetic-only estimates){speck}"
        )
    for run in document["runs"]:
        split = run.get("energy_split")
        if split:
            chip, host = split["chip"], split["host"]
            print(
                f"{run['label']} split: chip (Speck) "
                f"{chip['speck_low_uJ']:.1f}-{chip['speck_high_uJ']:.1f} uJ, "
                f"host {host['dense_45nm_uJ']:.1f} uJ dense / {host['event_45nm_uJ']:.1f} uJ event-driven "
                "at 45 nm per estimate (estimates)"
            )
    print(f"wrote {args.out}/analysis.json and figures")
    return 0
