"""The ``spiking-attitude`` command line.

Design choices:
- One module per sub-command under ``spiking_attitude.cli`` (``cmd_<name>.py``), each with
  ``add_arguments(parser)`` and ``run(args) -> int``. Command modules import nothing heavy at module
  level, so ``--help`` is instant and an optional dependency is only needed by the command using it.
- :class:`~spiking_attitude.errors.InputError` (bad files, fields, configs, options) becomes one line on
  stderr and exit status 2; any other exception is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from spiking_attitude import __version__
from spiking_attitude.errors import InputError

#: Sub-command name -> (module under spiking_attitude.cli, one-line help).
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("cmd_demo", "simulate a small dataset, train a small model, evaluate it and plot"),
    "simulate": ("cmd_simulate", "simulate a flight and its event camera into an HDF5 sequence"),
    "simulate-dataset": ("cmd_simulate_dataset", "simulate a whole dataset (splits) from a YAML config"),
    "convert": ("cmd_convert", "convert an AEDAT 4 file or an Event Camera Dataset folder to HDF5"),
    "info": ("cmd_info", "summarise an event recording"),
    "train": ("cmd_train", "train an estimator from a YAML config"),
    "evaluate": ("cmd_evaluate", "evaluate a checkpoint on whole sequences"),
    "analyze": ("cmd_analyze", "spike activity, synaptic operations and energy of a checkpoint"),
    "export": ("cmd_export", "export a checkpoint to ONNX, NIR or Speck"),
    "estimate": ("cmd_estimate", "estimates for an unlabeled recording, a network stream or a camera"),
    "fly": ("cmd_fly", "fly the simulator in closed loop with the network in place of the IMU"),
}


def _available_commands() -> dict[str, object]:
    modules = {}
    for name, (module_name, _) in COMMANDS.items():
        try:
            modules[name] = importlib.import_module(f"spiking_attitude.cli.{module_name}")
        except ModuleNotFoundError as err:
            if err.name != f"spiking_attitude.cli.{module_name}":
                raise
    return modules


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, object]]:
    parser = argparse.ArgumentParser(
        prog="spiking-attitude",
        description="Flight attitude and rotation rate from a downward event camera, no IMU.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    modules = _available_commands()
    for name, module in modules.items():
        p = sub.add_parser(name, help=COMMANDS[name][1], description=COMMANDS[name][1])
        module.add_arguments(p)
    return parser, modules


def main(argv: Sequence[str] | None = None) -> int:
    parser, modules = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(modules[args.command].run(args) or 0)
    except InputError as err:
        print(f"spiking-attitude {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"spiking-attitude {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # Output piped into a reader that closed early (``| head``): not an error of ours.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    sys.exit(main())
