"""Score estimators on the held-out test flights: one table per estimator, beside the mean label.

    spiking-attitude simulate-dataset --config experiments/configs/dataset_heldout.yaml --out data/heldout
    python experiments/evaluate_heldout.py vision runs/x/best.pt --data data/heldout --out eval/heldout

For every checkpoint (a path or a shipped name) and every test split of the held-out dataset
(``test_arena``, ``test_office``, ``test_outdoor``, ``test_poster``: whatever ``splits.yaml`` lists),
``spiking-attitude evaluate``'s figures are written to ``OUT/<name>/<split>/`` (metrics.json, plots),
and ``OUT/heldout.md`` / ``OUT/heldout.json`` hold the table: attitude and rate RMSE and their ratios
to the mean training label's (whole sequences without reset, ``fc`` labels, as the paper scores),
MASD, delay, and the targets of issue 13 where they apply, each marked met or missed.

Design choices:
- The held-out flights are a dataset of their own (``dataset_heldout.yaml``): seeds no training or
  validation config uses, the arena's unseen east part and three scenes never trained on. Nothing
  selects a model on them; this script only reports.
- A finished evaluation (its ``metrics.json`` and a marker of the checkpoint's SHA-256) is kept, so a
  rerun after adding an estimator evaluates only the new one.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path
from typing import Any

import yaml

from spiking_attitude.errors import InputError
from spiking_attitude.train.run_dir import write_text_atomic

#: Issue 13's targets for the shipped `vision` (ratios to the mean label; the arena's attitude also
#: in degrees), and for `vision_snn`.
TARGETS: dict[str, dict[str, dict[str, float]]] = {
    "vision": {
        "test_arena": {"attitude_ratio": 0.30, "attitude_rmse_deg": 1.5, "rate_ratio": 0.25},
        "test_office": {"attitude_ratio": 0.6, "rate_ratio": 0.4},
        "test_poster": {"rate_ratio": 0.4},
    },
    "vision_snn": {"test_arena": {"attitude_ratio": 0.45, "rate_ratio": 0.4}},
}


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def held_out_sets(data: Path) -> dict[str, list[Path]]:
    """Split name -> files of a held-out dataset folder (its splits.yaml), every file checked."""
    splits_file = data / "splits.yaml"
    if not splits_file.is_file():
        raise InputError(splits_file, None, "the held-out dataset's split file (simulate-dataset writes it)")
    splits = yaml.safe_load(splits_file.read_text(encoding="utf-8")) or {}
    sets = {}
    for name, entries in splits.items():
        files = [data / (e if isinstance(e, str) else e["path"]) for e in entries]
        for f in files:
            if not f.is_file():
                raise InputError(splits_file, name, "existing sequence files", str(f))
        sets[name] = files
    if not sets:
        raise InputError(splits_file, None, "at least one test split")
    return sets


def figures(metrics: dict[str, Any]) -> dict[str, Any]:
    ref = metrics["reference"]
    row = {
        "attitude_rmse_deg": metrics["attitude_rmse_deg"],
        "rate_rmse_dps": metrics["rate_rmse_dps"],
        "attitude_masd_deg": metrics["attitude_masd_deg"],
        "rate_masd_dps": metrics["rate_masd_dps"],
        "reference_attitude_rmse_deg": ref["attitude_rmse_deg"],
        "reference_rate_rmse_dps": ref["rate_rmse_dps"],
        "attitude_ratio": metrics["attitude_rmse_deg"] / ref["attitude_rmse_deg"],
        "rate_ratio": metrics["rate_rmse_dps"] / ref["rate_rmse_dps"],
        "n_frames": metrics["n_frames"],
    }
    delays = [metrics["per_axis"][axis]["delay_ms"] for axis in ("roll", "pitch")]
    row["delay_ms"] = {what: [d.get(what) for d in delays] for what in ("attitude", "rate")}  # roll, pitch
    return row


def check_targets(model_name: str, split: str, row: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Each target of issue 13 that applies: the limit, the figure and whether it is met."""
    out = {}
    for key, limit in TARGETS.get(model_name, {}).get(split, {}).items():
        value = row[key]
        out[key] = {"limit": limit, "value": value, "met": bool(value <= limit)}
    return out


def checkpoint_label(checkpoint: str, path: Path) -> str:
    """The table's name of a checkpoint: a shipped name as given, a run's ``best.pt`` or ``last.pt``
    by its run folder, any other file by its own name (``experiments/init/vision_2026-12-23.pt`` ->
    ``vision_2026-12-23``), so that two files of one folder never share a row."""
    if "/" not in checkpoint and not checkpoint.endswith(".pt"):
        return checkpoint
    return path.parent.name if path.name in ("best.pt", "last.pt") else path.stem


def evaluate_all(
    checkpoints: list[str], data: Path, out: Path, threads: int | None = 1, progress: bool = True
) -> dict[str, Any]:
    from spiking_attitude.evaluate import evaluate_checkpoint
    from spiking_attitude.train.checkpoint import read_checkpoint, resolve_checkpoint

    sets = held_out_sets(data)
    resolved = {}
    for checkpoint in checkpoints:  # every checkpoint checked before any evaluation
        path = resolve_checkpoint(checkpoint)
        record = read_checkpoint(path)
        label = checkpoint_label(checkpoint, path)
        if label in resolved:
            raise InputError(checkpoint, None, "checkpoints with distinct labels", f"{label!r} twice")
        resolved[label] = (path, record["model"]["name"])
    document: dict[str, Any] = {"data": str(data), "estimators": {}}
    for label, (path, model_name) in resolved.items():
        sha = _sha256(path)
        rows = {}
        for split, files in sets.items():
            folder = out / label / split
            marker = folder / "checkpoint.json"
            if marker.is_file() and json.loads(marker.read_text()).get("sha256") == sha:
                metrics = json.loads((folder / "metrics.json").read_text())
            else:
                metrics = evaluate_checkpoint(path, files, folder, progress=progress, threads=threads)
                write_text_atomic(marker, json.dumps({"checkpoint": str(path), "sha256": sha}))
            row = figures(metrics)
            row["targets"] = check_targets(model_name, split, row)
            rows[split] = row
        document["estimators"][label] = {
            "checkpoint": str(path),
            "model": model_name,
            "sha256": sha,
            "sets": rows,
        }
    write_text_atomic(out / "heldout.json", json.dumps(document, indent=2))
    write_text_atomic(out / "heldout.md", table(document))
    return document


def table(document: dict[str, Any]) -> str:
    lines = [
        "# Held-out test flights",
        "",
        "Whole sequences without reset, against the flight controller's labels (`fc`). Ratio: RMSE over "
        "the mean training label's (1.00: no better than answering the training mean). Delay: the shift "
        "of best correlation, roll / pitch, positive when the estimate lags. Targets (issue 13) after "
        "the figure: met or MISSED.",
        "",
        "| estimator | test set | frames | attitude RMSE [deg] (ratio) | rate RMSE [deg/s] (ratio) "
        "| MASD att / rate | delay att / rate [ms] |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, est in document["estimators"].items():
        for split, row in est["sets"].items():
            t = row["targets"]
            att = f"{row['attitude_rmse_deg']:.2f} ({row['attitude_ratio']:.2f}{_mark(t, 'attitude_ratio')})"
            if "attitude_rmse_deg" in t:
                att += f", {'met' if t['attitude_rmse_deg']['met'] else 'MISSED'} <= 1.5 deg"
            rate = f"{row['rate_rmse_dps']:.1f} ({row['rate_ratio']:.2f}{_mark(t, 'rate_ratio')})"
            d = row["delay_ms"]
            delay = f"{_pair(d['attitude'])} / {_pair(d['rate'])}"
            lines.append(
                f"| `{label}` | {split} | {row['n_frames']} | {att} | {rate} | "
                f"{row['attitude_masd_deg']:.2f} / {row['rate_masd_dps']:.1f} | {delay} |"
            )
    return "\n".join(lines) + "\n"


def _mark(targets: dict[str, Any], key: str) -> str:
    if key not in targets:
        return ""
    return f" {'met' if targets[key]['met'] else 'MISSED'} <= {targets[key]['limit']:g}"


def _pair(values: list[Any]) -> str:
    return ", ".join("-" if v is None else f"{v:g}" for v in values)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", nargs="+", help="checkpoint files or shipped names")
    parser.add_argument("--data", type=Path, required=True, help="the held-out dataset folder")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    try:
        document = evaluate_all(args.checkpoints, args.data, args.out, args.threads, not args.no_progress)
    except InputError as err:
        print(f"evaluate_heldout: error: {err}", file=sys.stderr)
        return 2
    print(f"wrote {args.out / 'heldout.md'} ({len(document['estimators'])} estimators)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
