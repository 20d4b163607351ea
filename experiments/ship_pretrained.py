"""Turn a training run into a shipped pretrained estimator: a slim checkpoint and its model card.

    python experiments/ship_pretrained.py RUN --name vision --metrics EVAL/metrics.json

writes ``spiking_attitude/pretrained/<name>.pt`` (weights, model spec, training config, training
label statistics, provenance and metrics; no optimiser or RNG state) and ``<name>.md`` (the model
card: data, config, metrics against the mean-label reference, git revision, how to reproduce).
Then ``spiking_attitude.load_checkpoint("<name>")`` and every ``--checkpoint <name>`` load it.

Design choices:
- The shipped file is a checkpoint of the same format as a run's (optimizer etc. set to None), so
  one loader serves both and a shipped estimator can be evaluated, analysed or exported like any run.
- Card and record name no absolute path of the machine that trained them: data paths are relative
  to the run directory (the card shows them from the repository root) and named by SHA-256 where the
  run recorded it; the code is a commit plus the files that differed from it (or says that a record
  predating that list had uncommitted changes it did not name). :func:`portable_record` also mends
  records made before this was so.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

import yaml

from spiking_attitude.errors import InputError
from spiking_attitude.provenance import REPOSITORY_ROOT, portable_command
from spiking_attitude.train.checkpoint import PRETRAINED_DIR, atomic_torch_save, build_model, read_checkpoint
from spiking_attitude.train.run_dir import write_text_atomic


def _relative_to(path: Any, folder: Path) -> Any:
    if isinstance(path, str) and Path(path).is_absolute():
        return os.path.relpath(path, folder)
    return path


def portable_record(record: dict[str, Any], run_dir: Path, root: Path = REPOSITORY_ROOT) -> dict[str, Any]:
    """``record`` without absolute paths: config file paths and evaluated files relative to the run
    directory ``run_dir``, the command line without the program's folder, a ``-dirty`` revision
    split into the commit and ``git_modified: "not recorded"`` (an older record without the suffix
    was clean: ``[]``), and ``provenance.run_dir`` relative
    to ``root``, the checkout the run was made in (this one, unless a record made elsewhere is mended).
    """
    from spiking_attitude.train.config_tree import relative_paths

    where = (Path(run_dir) if Path(run_dir).is_absolute() else Path.cwd() / run_dir).resolve()
    record = dict(record)
    if record.get("config"):
        record["config"] = relative_paths(record["config"], where)
    prov = dict(record.get("provenance") or {})
    revision = str(prov.get("git_revision", "unknown"))
    if revision.endswith("-dirty"):
        prov["git_revision"] = revision.removesuffix("-dirty")
        prov["git_modified"] = "not recorded"
    elif "git_modified" not in prov and revision != "unknown":
        prov["git_modified"] = []  # an older record: a revision without "-dirty" was a clean checkout
    if prov.get("command"):
        prov["command"] = portable_command(str(prov["command"]).split(), cwd=root)
    try:
        prov["run_dir"] = where.relative_to(Path(root).resolve()).as_posix()
    except ValueError:
        prov["run_dir"] = where.name
    record["provenance"] = prov
    metrics = dict(record.get("metrics") or {})
    if isinstance(metrics.get("evaluation"), dict):
        evaluation = dict(metrics["evaluation"])
        evaluation["files"] = [_relative_to(f, where) for f in evaluation.get("files") or []]
        metrics["evaluation"] = evaluation
    record["metrics"] = metrics
    return record


def code_line(prov: dict[str, Any]) -> str:
    """The card's line on the code: version, commit, and whether the files differed from it."""
    modified = prov.get("git_modified")
    if modified == []:
        state = "a clean checkout"
    elif isinstance(modified, list):
        state = "with local changes to " + ", ".join(f"`{m}`" for m in modified)
    elif modified == "not recorded":
        state = "with uncommitted changes; the record, made before records listed them, does not name which"
    else:
        state = "checkout state unknown"
    return (
        f"- Code: spiking-attitude {prov.get('version')}, git revision `{prov.get('git_revision')}` "
        f"({state}), torch {prov.get('torch')}, trained {prov.get('created')} on `{prov.get('platform')}`."
    )


def slim_record(record: dict[str, Any], evaluation: dict[str, Any] | None) -> dict[str, Any]:
    """The shipped checkpoint: the run's record without training state, with evaluation figures."""
    metrics = dict(record.get("metrics") or {})
    if evaluation is not None:
        metrics["evaluation"] = {
            key: evaluation.get(key)
            for key in (
                "attitude_rmse_deg",
                "attitude_masd_deg",
                "rate_rmse_dps",
                "rate_masd_dps",
                "n_frames",
            )
        }
        metrics["evaluation"]["reference"] = {
            key: evaluation["reference"].get(key) for key in ("attitude_rmse_deg", "rate_rmse_dps")
        }
        metrics["evaluation"]["files"] = evaluation.get("files")
    progress = record.get("progress") or {}
    return {
        "format": record["format"],
        "model": record["model"],
        "state_dict": {k: v.float().contiguous() for k, v in record["state_dict"].items()},
        "optimizer": None,
        "scheduler": None,
        "scaler": None,
        "rng": None,
        "progress": {
            k: progress.get(k) for k in ("epoch", "step", "frames_seen", "best_val_loss", "best_step")
        },
        "config": record.get("config"),
        "data": record.get("data"),
        "provenance": record.get("provenance"),
        "metrics": metrics,
        **({"deployment": record["deployment"]} if record.get("deployment") else {}),
    }


def _row(name: str, block: dict[str, Any]) -> str:
    def f(key: str) -> str:
        value = block.get(key)
        return "n/a" if value is None else f"{value:.2f}"

    return (
        f"| {name} | {f('attitude_rmse_deg')} | {f('attitude_masd_deg')} | {f('rate_rmse_dps')} "
        f"| {f('rate_masd_dps')} |"
    )


def _from_repository(path: str) -> str:
    """``path`` relative to the repository root when it lies inside it (cards read the same anywhere)."""
    try:
        return Path(path).resolve().relative_to(REPOSITORY_ROOT).as_posix()
    except ValueError:
        return str(path)


def training_lines(prov: dict[str, Any], progress: dict[str, Any]) -> list[str]:
    """The card's lines on how the weights were trained (and from what, for a fine-tuning)."""
    lines = [
        f"- Trained: {progress.get('step')} optimiser steps ({progress.get('frames_seen')} frames), "
        f"best validation loss {progress.get('best_val_loss')} at step {progress.get('best_step')}."
    ]
    init = prov.get("init")
    if isinstance(init, dict):
        lines.append(
            f"- Started from `{init.get('checkpoint')}` (step {init.get('step')} of its "
            f"own training, git `{str(init.get('git_revision'))[:12]}`, SHA-256 "
            f"`{str(init.get('sha256'))[:16]}...`), not from scratch."
        )
    return lines


def deployment_lines(record: dict[str, Any]) -> list[str]:
    """The card's line on the recorded chip settings (``deployment.speck``), if any."""
    ticks = ((record.get("deployment") or {}).get("speck") or {}).get("bias_ticks")
    if ticks is None:
        return []
    return [
        f"- On Speck: biases added {ticks} times a 5 ms frame (slow clock {200 * ticks} Hz); "
        "`export speck` uses this unless `--bias-ticks` says otherwise (docs/speck.md, *Accuracy "
        "after quantization*)."
    ]


def conversion_lines(record: dict[str, Any]) -> list[str]:
    """For a checkpoint made by ANN-to-SNN conversion (``experiments/speck_ann_convert.py``, which
    records ``provenance.conversion``): what was trained, how it was converted; else ``[]``.

    Design choice: the converted record keeps the ANN's training config (its data section is how
    evaluation reads frames), so the card says that its config is the ANN's and that the spiking
    network itself took no optimiser step, rather than print "0 optimiser steps".
    """
    prov = record.get("provenance") or {}
    conversion, init = prov.get("conversion"), prov.get("init")
    if not isinstance(conversion, dict) or not isinstance(init, dict):
        return []
    ann = (record.get("config") or {}).get("model", {}).get("name", "the ANN")
    floor = record["model"]["options"].get("min_v")
    steps = (record.get("progress") or {}).get("step") or 0
    tuned = f"then fine-tuned {steps} steps" if steps else "not fine-tuned as a spiking network"
    return [
        f"- Made by ANN-to-SNN conversion: `{ann}` trained for {init.get('step')} optimiser steps "
        f"(the config below), converted by `experiments/speck_ann_convert.py` (per-layer weight "
        f"normalisation at the {conversion.get('percentile')}th percentile of each layer's activations "
        f"on {conversion.get('n_frames')} training frames, {conversion.get('spikes_at_percentile'):g} "
        f"spikes per step there, membrane floor {floor}); {tuned}.",
        f"- The ANN: `{init.get('checkpoint')}` (git `{str(init.get('git_revision'))[:12]}`, SHA-256 "
        f"`{str(init.get('sha256'))[:16]}...`).",
    ]


def ann_run_dir(record: dict[str, Any]) -> Path | None:
    """For a converted checkpoint, the ANN's run directory: its config's relative paths (the data)
    are relative to that run, not to the folder the converted file was put in; else ``None``."""
    prov = record.get("provenance") or {}
    init = prov.get("init")
    if not isinstance(prov.get("conversion"), dict) or not isinstance(init, dict):
        return None
    if not init.get("checkpoint"):
        return None
    checkpoint = Path(str(init["checkpoint"]))
    return (checkpoint if checkpoint.is_absolute() else REPOSITORY_ROOT / checkpoint).parent


def model_card(
    name: str,
    record: dict[str, Any],
    evaluation: dict[str, Any] | None,
    run_dir: Path,
    also: dict[str, dict[str, Any]] | None = None,
    status: str | None = None,
) -> str:
    """Markdown: what the estimator is, what it was trained on, how well it does, how to redo it."""
    from spiking_attitude import models

    model = build_model(record)
    prov = record.get("provenance") or {}
    progress = record.get("progress") or {}
    config = record.get("config") or {}
    stats = record.get("data") or {}
    lines = [
        f"# Pretrained estimator `{name}`",
        "",
        *([f"**Status.** {status}", ""] if status else []),
        f"- Variant: `{record['model']['name']}` with options `{record['model']['options']}`, "
        f"{models.count_parameters(model):,} parameters, input frames {tuple(model.input_shape)}.",
        f'- Load: `spiking_attitude.load_checkpoint("{name}")`, or `--checkpoint {name}` on any command.',
        *(conversion_lines(record) or training_lines(prov, progress)),
        code_line(prov),
        *deployment_lines(record),
        f"- Labels: `{stats.get('labels', 'fc')}`; mean training label (rad, rad/s), the reference "
        f"predictor: {stats.get('label_mean')}.",
        "",
        "## Data",
        "",
    ]
    data = dict(config.get("data", {}))
    if "splits" in data:  # the record names it from the run directory; the card from the repository
        splits = Path(data["splits"])
        where = REPOSITORY_ROOT / prov["run_dir"] if prov.get("run_dir") else Path(run_dir).resolve()
        data["splits"] = _from_repository(os.path.normpath(where / splits))
        config = {**config, "data": data}
    lines += [f"- {key}: `{value}`" for key, value in data.items()]
    files = prov.get("data") or {}
    if files:
        lines += ["", "Files by content (SHA-256, path relative to the run directory):", ""]
        lines += [
            f"- {split}: `{row['path']}` ({row['bytes']:,} bytes) `{row['sha256']}`"
            for split, rows in files.items()
            for row in rows
        ]
    lines += ["", "## Metrics", ""]
    if evaluation is None:
        lines.append("No evaluation given (`--metrics`); see the validation figures in the checkpoint.")
    else:
        lines += [
            f"Whole test sequences without reset, against the `{evaluation.get('labels', 'fc')}` labels, "
            f"{evaluation.get('n_frames')} frames:",
            "",
            "| predictor | attitude RMSE [deg] | attitude MASD [deg] | rate RMSE [deg/s] "
            "| rate MASD [deg/s] |",
            "|---|---|---|---|---|",
            _row(name, evaluation),
            _row("mean training label", evaluation["reference"]),
        ]
        if evaluation.get("gt"):
            lines += [
                _row(f"{name} vs gt", evaluation["gt"]),
                _row("mean label vs gt", evaluation["gt"]["reference"]),
            ]
        lines += ["", "Files: " + ", ".join(f"`{Path(f).name}`" for f in evaluation.get("files", []))]
    for label, other in (also or {}).items():
        lines += [
            "",
            f"Other scene, `{label}` ({other.get('n_frames')} frames, not seen in training; "
            + ", ".join(f"`{Path(f).name}`" for f in other.get("files", []))
            + "):",
            "",
            "| predictor | attitude RMSE [deg] | attitude MASD [deg] | rate RMSE [deg/s] "
            "| rate MASD [deg/s] |",
            "|---|---|---|---|---|",
            _row(name, other),
            _row("mean training label", other["reference"]),
        ]
    lines += [
        "",
        "## Config" + (" (the ANN's training)" if conversion_lines(record) else ""),
        "",
        "```yaml",
        yaml.safe_dump(config, sort_keys=False).rstrip(),
        "```",
        "",
        "## Reproduce",
        "",
        f"Trained into `{prov.get('run_dir') or Path(run_dir).name}`; see docs/estimators.md, *Shipped "
        "estimators*, for the dataset and training commands.",
        "",
    ]
    return "\n".join(lines)


def read_metrics(path: Path, option: str | None) -> dict[str, Any]:
    """A metrics.json written by ``spiking-attitude evaluate``."""
    if not path.is_file():
        raise InputError(path, option, "an existing metrics.json", "no such file")
    return json.loads(path.read_text(encoding="utf-8"))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="run directory holding best.pt (or a checkpoint file)")
    parser.add_argument("--name", required=True, help="pretrained name (file stem), e.g. vision")
    parser.add_argument("--metrics", type=Path, help="metrics.json of spiking-attitude evaluate on test data")
    parser.add_argument(
        "--also",
        action="append",
        default=[],
        metavar="LABEL=METRICS",
        help="metrics.json of another test set (e.g. office=EVAL/metrics.json), shown in the card",
    )
    parser.add_argument("--status", help="a sentence on how good the estimator is, shown first in the card")
    parser.add_argument(
        "--speck-bias-ticks",
        type=int,
        default=None,
        metavar="N",
        help="record the chip's leak-clock ticks per 5 ms frame that `export speck` uses for this "
        "estimator (chosen on validation flights with experiments/speck_quantization.py)",
    )
    parser.add_argument("--out", type=Path, default=PRETRAINED_DIR, help="folder (default: the package's)")
    args = parser.parse_args(argv)
    try:
        source = args.run / "best.pt" if args.run.is_dir() else args.run
        record = read_checkpoint(source)
        evaluation = None if args.metrics is None else read_metrics(args.metrics, None)
        also = {}
        for item in args.also:
            label, _, path = item.partition("=")
            if not label or not path:
                raise InputError(item, "--also", "LABEL=METRICS (a label, '=', a metrics.json)")
            also[label] = read_metrics(Path(path), "--also")
        run_dir = ann_run_dir(record) or (args.run if args.run.is_dir() else args.run.parent)
        if args.speck_bias_ticks is not None:
            if args.speck_bias_ticks < 1:
                raise InputError(None, "--speck-bias-ticks", "a positive integer", str(args.speck_bias_ticks))
            record = {**record, "deployment": {"speck": {"bias_ticks": args.speck_bias_ticks}}}
        slim = portable_record(slim_record(record, evaluation), run_dir)
        build_model(slim, source)  # the slim record must load
        args.out.mkdir(parents=True, exist_ok=True)
        pt = atomic_torch_save(slim, args.out / f"{args.name}.pt")
        md = write_text_atomic(
            args.out / f"{args.name}.md", model_card(args.name, slim, evaluation, args.run, also, args.status)
        )
    except InputError as err:
        print(f"ship_pretrained: error: {err}", file=sys.stderr)
        return 2
    print(f"wrote {pt} ({pt.stat().st_size / 1e6:.2f} MB) and {md}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
