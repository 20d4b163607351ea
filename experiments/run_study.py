"""Run a study: several trainings that differ from one base config, each evaluated on the same test sets.

    python experiments/run_study.py experiments/studies/network_comparison_recipe_cpu.yaml --out studies/nc
    python experiments/run_study.py STUDY.yaml --out DIR --max-steps 20   # a smoke test of the same path

A study file names a base training config, the runs (each a mapping of fields that override the
base, as a config that ``extends`` it would hold; ``common`` overrides every run) and the test sets
(file globs)::

    name: network_comparison_recipe_cpu
    base: ../configs/train_vision_recipe_next.yaml
    runs:
      vision: {}
      vision_ff: {model: {name: vision_ff}}
    test:
      arena: ../../data/heldout_quarter/test_arena/*.h5

It writes ``DIR/configs/<run>.yaml`` (``extends`` the base), trains into ``DIR/runs/<run>``, evaluates
each run's ``best.pt`` on every test set into ``DIR/eval/<run>/<set>/`` and collects the figures in
``DIR/study.md`` and ``DIR/study.json``, each beside the mean-label predictor's.

Design choices:
- Every run's config is written and validated, and every test glob resolved, before the first
  training starts: a typo in the fifth run costs a second, not four trainings.
- A run directory with ``last.pt`` is resumed (a finished run returns at once), and an evaluation
  with its ``metrics.json`` is kept, so an interrupted study continues where it stopped.
- Runs are trained one after the other in this process: on a CPU that is what the cores allow, and on
  a many-GPU machine the runs of a study can be split with ``--only``.
"""

from __future__ import annotations

import argparse
import glob
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import yaml

from spiking_attitude.errors import InputError
from spiking_attitude.train.config_tree import read_yaml_mapping
from spiking_attitude.train.run_dir import write_text_atomic
from spiking_attitude.train.schema import from_mapping, to_plain


@dataclass(frozen=True)
class BudgetSection:
    """Every run gets the same training CPU time (``experiments/budget.py``)."""

    cpu_minutes: float
    readings: list[float] = field(default_factory=lambda: [15.0, 30.0, 60.0])  # CPU-minutes
    validate_every_cpu_minutes: float = 5.0
    calibration_steps: int = 8


@dataclass(frozen=True)
class StudyConfig:
    """A study file (paths relative to it)."""

    name: str
    base: str
    runs: dict[str, dict[str, Any]]
    test: dict[str, list[str]] = field(default_factory=dict)
    budget: BudgetSection | None = None
    description: str = ""
    common: dict[str, Any] = field(default_factory=dict)  # overrides for every run, under its own
    max_frames: int | None = None  # evaluate only the first N frames of each test file
    threads: int | None = None  # torch threads for the evaluations
    labels: list[Literal["fc", "gt"]] = field(default_factory=lambda: ["fc"])  # label blocks in the table


def read_study(path: Path) -> StudyConfig:
    """The study file, checked: every field, the base config, the run names."""
    if not path.is_file():
        raise InputError(path, None, "an existing study file (YAML)", "no such file")
    data = read_yaml_mapping(path)
    if isinstance(data, dict) and isinstance(data.get("test"), dict):
        data["test"] = {k: [v] if isinstance(v, str) else v for k, v in data["test"].items()}
    study = from_mapping(StudyConfig, data, str(path))
    if not study.runs:
        raise InputError(path, "runs", "at least one run (name: overrides)")
    if not study.test and study.budget is None:
        raise InputError(
            path, "test", "test sets (name: file glob), or a budget section (validation readings)"
        )
    if study.budget is not None:
        b = study.budget
        if b.cpu_minutes <= 0 or b.validate_every_cpu_minutes <= 0 or b.calibration_steps < 1:
            raise InputError(
                path, "budget", "positive cpu_minutes, validate_every_cpu_minutes, calibration_steps"
            )
        if any(m <= 0 or m > b.cpu_minutes for m in b.readings):
            raise InputError(path, "budget.readings", f"CPU-minutes in (0, {b.cpu_minutes:g}]", b.readings)
    for name, overrides in study.runs.items():
        if not name.replace("_", "").replace("-", "").isalnum():
            raise InputError(path, f"runs.{name}", "a run name of letters, digits, '_' and '-'")
        if not isinstance(overrides, dict):
            raise InputError(path, f"runs.{name}", "a mapping of config fields (or {})", repr(overrides))
        if "extends" in overrides:
            raise InputError(path, f"runs.{name}.extends", "no extends: every run extends the study's base")
    if not (path.parent / study.base).is_file():
        raise InputError(path, "base", "an existing training config", study.base)
    return study


def resolve_test_sets(study: StudyConfig, path: Path) -> dict[str, list[Path]]:
    """Test set name -> its files (globs relative to the study file); an empty set is an error."""
    sets = {}
    for name, patterns in study.test.items():
        files = sorted({Path(f) for p in patterns for f in glob.glob(str(path.parent / p))})
        if not files:
            raise InputError(path, f"test.{name}", "files matching " + ", ".join(patterns), "none")
        sets[name] = files
    return sets


def write_run_configs(
    study: StudyConfig,
    path: Path,
    out: Path,
    max_steps: int | None,
    only: list[str] | None,
    check_data_files: bool = True,
    calibrate: bool = False,
) -> dict[str, Any]:
    """``out/configs/<run>.yaml`` for every run, each loaded (validated, data files checked).

    With a ``budget`` and ``calibrate``, every run's CPU time per step is measured (once: kept in
    ``out/configs/<run>.calibration.json``) and its ``max_steps`` and validation cadence set from it.
    A run that differs from an already calibrated one in ``run.seed`` alone takes that calibration.
    """
    from experiments import budget as fixed_budget
    from spiking_attitude.train import load_config

    base = (path.parent / study.base).resolve()
    names = list(study.runs) if not only else only
    unknown = [n for n in names if n not in study.runs]
    if unknown:
        raise InputError(None, "--only", f"run names of the study ({', '.join(study.runs)})", unknown[0])
    (out / "configs").mkdir(parents=True, exist_ok=True)
    configs = {}
    for name in names:
        overrides = _run_overrides(study, path, name)
        if max_steps is not None:
            overrides.setdefault("optim", {}).update(max_steps=max_steps, epochs=None)
        target = out / "configs" / f"{name}.yaml"
        header = f"# run '{name}' of the study {path}\n"
        write_text_atomic(
            target, header + yaml.safe_dump({"extends": str(base), **overrides}, sort_keys=False)
        )
        configs[name] = load_config(target, check_data_files)
    if not (calibrate and study.budget is not None and max_steps is None):
        return configs
    b = study.budget
    for name in names:  # every config is valid: now measure, then size each run
        marker = out / "configs" / f"{name}.calibration.json"
        calibration = fixed_budget.read_calibration(marker)
        if calibration is None:
            calibration = _seed_sibling_calibration(study, path, out, name)
            if calibration is None:
                print(f"[study {study.name}] measuring the CPU time per step of {name}", file=sys.stderr)
                seconds = fixed_budget.step_cpu_seconds(configs[name], steps=b.calibration_steps)
                calibration = {"seconds_per_step": seconds, "steps": b.calibration_steps}
            write_text_atomic(marker, json.dumps(calibration))
        sized = fixed_budget.budget_overrides(
            calibration["seconds_per_step"], b.cpu_minutes, b.validate_every_cpu_minutes
        )
        overrides = _merged(_run_overrides(study, path, name), sized)
        target = out / "configs" / f"{name}.yaml"
        header = (
            f"# run '{name}' of the study {path}: {b.cpu_minutes:g} CPU-minutes at "
            f"{calibration['seconds_per_step']:.4f} CPU-s per step (measured)\n"
        )
        write_text_atomic(
            target, header + yaml.safe_dump({"extends": str(base), **overrides}, sort_keys=False)
        )
        configs[name] = load_config(target, check_data_files)
    return configs


def _without_seed(overrides: dict[str, Any]) -> dict[str, Any]:
    """A run's overrides less ``run.seed``: what its CPU time per step depends on."""
    plain = json.loads(json.dumps(overrides))
    run = plain.get("run", {})
    run.pop("seed", None)
    if not run:
        plain.pop("run", None)
    return plain


def _seed_sibling_calibration(study: StudyConfig, path: Path, out: Path, name: str) -> dict[str, Any] | None:
    """The calibration of another run of the study that differs from ``name`` in ``run.seed`` alone,
    if one was measured: seed rows then differ in the seed only, not also in a measurement's noise
    (which sets ``max_steps`` and with it the schedule)."""
    from experiments import budget as fixed_budget

    for other in seed_siblings(study, path, name):
        found = fixed_budget.read_calibration(out / "configs" / f"{other}.calibration.json")
        if found is not None:
            return found
    return None


def seed_siblings(study: StudyConfig, path: Path, name: str) -> list[str]:
    """The other runs of the study that differ from ``name`` in ``run.seed`` alone, in study order."""
    own = _without_seed(_run_overrides(study, path, name))
    return [
        other
        for other in study.runs
        if other != name and _without_seed(_run_overrides(study, path, other)) == own
    ]


def seed_variant(study: StudyConfig, path: Path, name: str) -> str:
    """The variant ``name`` is a training seed of: the first run of the study (in its order) with the
    same fields but ``run.seed``, which may be ``name`` itself. Results group runs by it."""
    siblings = {name, *seed_siblings(study, path, name)}
    return next(other for other in study.runs if other in siblings)


def _run_overrides(study: StudyConfig, path: Path, name: str) -> dict[str, Any]:
    """The run's fields (``common`` merged with its own), file paths made absolute against the study
    file's folder: the run config is written elsewhere, and a path means what the study file says."""
    from spiking_attitude.train.config_tree import absolute_paths

    return absolute_paths(_merged(study.common, study.runs[name]), path.parent.resolve())


def _merged(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    """``override`` merged into a copy of ``base``, mappings key by key (as ``extends`` merges)."""
    merged = json.loads(json.dumps(base))  # a deep copy of plain data
    for key, value in override.items():
        both = isinstance(merged.get(key), dict) and isinstance(value, dict)
        merged[key] = _merged(merged[key], value) if both else json.loads(json.dumps(value))
    return merged


def _figures(metrics: dict[str, Any]) -> dict[str, Any]:
    keys = ("attitude_rmse_deg", "attitude_masd_deg", "rate_rmse_dps", "rate_masd_dps")
    return {
        **{k: metrics[k] for k in keys},
        "reference": {k: metrics["reference"][k] for k in ("attitude_rmse_deg", "rate_rmse_dps")},
        "per_axis": {  # the prediction delay of the paper's Fig. 4, per axis and quantity
            axis: {k: figures[k] for k in ("delay_ms", "peak_correlation")}
            for axis, figures in metrics.get("per_axis", {}).items()
        },
        "n_frames": metrics.get("n_frames"),
    }


def run_study(
    path: Path, out: Path, max_steps: int | None = None, only: list[str] | None = None, progress: bool = True
) -> dict[str, Any]:
    """Train and evaluate every run of the study; returns (and writes) the collected figures.

    The document holds every run of the study that has results in ``out``, also those trained by
    another process (``--only`` splits a study over processes or machines; the last to finish
    writes the whole table).
    """
    from experiments import budget as fixed_budget
    from spiking_attitude.provenance import provenance
    from spiking_attitude.train import train

    study = read_study(path)
    sets = resolve_test_sets(study, path)
    configs = write_run_configs(study, path, out, max_steps, only, calibrate=True)
    for name, config in configs.items():
        run_dir = out / "runs" / name
        print(f"[study {study.name}] training {name} into {run_dir}", file=sys.stderr, flush=True)
        result = train(config, run_dir, resume=(run_dir / "last.pt").is_file())
        if result.status == "interrupted":
            raise KeyboardInterrupt
        evaluate_run(study, sets, out, name, progress)
    results = {}
    for name in study.runs:
        run_dir = out / "runs" / name
        if not (run_dir / "last.pt").is_file():
            continue
        results[name] = collect_run(study, sets, out, name)
    document = {
        "study": study.name,
        "description": study.description,
        "file": str(path),
        "budget": None if study.budget is None else to_plain(study.budget),
        "runs": results,
        "provenance": provenance(),
    }
    write_text_atomic(out / "study.json", json.dumps(document, indent=2))
    write_text_atomic(out / "study.md", study_table(study, document))
    if study.budget is not None:
        curves = {name: run["curve"] for name, run in results.items()}
        fixed_budget.plot_curves(curves, out / "study_curves.png", f"study {study.name}")
    return document


def evaluate_run(
    study: StudyConfig, sets: dict[str, list[Path]], out: Path, name: str, progress: bool
) -> None:
    """Evaluate the run's checkpoint (best.pt, else last.pt) on every test set, unless already done."""
    from spiking_attitude.evaluate import evaluate_checkpoint
    from spiking_attitude.train.checkpoint import read_checkpoint

    run_dir = out / "runs" / name
    checkpoint, step, trained = _checkpoint_of(run_dir, read_checkpoint)
    for set_name, files in sets.items():
        eval_dir = out / "eval" / name / set_name
        marker = eval_dir / "checkpoint.json"  # which checkpoint the evaluation there is of
        evaluated = {"checkpoint": str(checkpoint), "step": step, "trained_steps": trained}
        if marker.is_file() and json.loads(marker.read_text()) == evaluated:
            continue
        evaluate_checkpoint(
            checkpoint, files, eval_dir, max_frames=study.max_frames, progress=progress, threads=study.threads
        )
        write_text_atomic(marker, json.dumps(evaluated))


def _checkpoint_of(run_dir: Path, read_checkpoint) -> tuple[Path, int, int]:
    last = read_checkpoint(run_dir / "last.pt")
    best = run_dir / "best.pt"
    checkpoint = best if best.is_file() else run_dir / "last.pt"
    step = read_checkpoint(checkpoint)["progress"]["step"] if best.is_file() else last["progress"]["step"]
    return checkpoint, step, last["progress"]["step"]


def collect_run(study: StudyConfig, sets: dict[str, list[Path]], out: Path, name: str) -> dict[str, Any]:
    """A run's figures: checkpoint, its test evaluations, throughput, validation curve, and with a budget
    its readings at the CPU-minute marks and its calibration."""
    from experiments import budget as fixed_budget
    from spiking_attitude.train.checkpoint import read_checkpoint

    run_dir = out / "runs" / name
    checkpoint, step, trained = _checkpoint_of(run_dir, read_checkpoint)
    run: dict[str, Any] = {"checkpoint": str(checkpoint), "step": step, "trained_steps": trained, "test": {}}
    for set_name in sets:
        eval_dir = out / "eval" / name / set_name
        marker = eval_dir / "checkpoint.json"
        evaluated = {"checkpoint": str(checkpoint), "step": step, "trained_steps": trained}
        if not (marker.is_file() and json.loads(marker.read_text()) == evaluated):
            continue  # not evaluated yet (trained by another process, or still training)
        metrics = json.loads((eval_dir / "metrics.json").read_text())
        blocks = {metrics["labels"]: metrics}
        if metrics.get("gt") and metrics["labels"] != "gt":
            blocks["gt"] = metrics["gt"]
        run["test"][set_name] = {k: _figures(v) for k, v in blocks.items()}
    rows = fixed_budget.validation_rows(run_dir)  # with or without a budget: what training cost
    run["throughput"] = fixed_budget.train_throughput(run_dir)
    run["curve"] = fixed_budget.curve(rows)
    run["best_validation"] = min(rows, key=lambda r: r["loss"]) if rows else None
    if study.budget is not None:
        run["readings"] = fixed_budget.readings(rows, study.budget.readings)
        calibration = fixed_budget.read_calibration(out / "configs" / f"{name}.calibration.json")
        run["calibration"] = calibration
    return run


def study_table(study: StudyConfig, document: dict[str, Any]) -> str:
    """Markdown: one row per run, one column per test set: attitude / rate RMSE (mean label's)."""
    sets = list(study.test)
    lines = [f"# Study `{study.name}`", "", study.description, ""]
    if study.budget is not None:
        lines += budget_table(study, document)
    for labels in study.labels if sets else []:
        lines += [
            f"Attitude RMSE [deg] / rate RMSE [deg/s] against `{labels}` labels, whole sequences without "
            "reset; in brackets the mean training label's.",
            "",
            "| run | checkpoint step (of) | " + " | ".join(sets) + " |",
            "|---|---|" + "---|" * len(sets),
        ]
        for name, run in document["runs"].items():
            cells = []
            for set_name in sets:
                block = run["test"].get(set_name, {}).get(labels)
                if block is None:
                    cells.append("-")
                    continue
                ref = block["reference"]
                cells.append(
                    f"{block['attitude_rmse_deg']:.2f} / {block['rate_rmse_dps']:.1f} "
                    f"({ref['attitude_rmse_deg']:.2f} / {ref['rate_rmse_dps']:.1f})"
                )
            steps = f"{run['step']} ({run['trained_steps']})"
            lines.append(f"| `{name}` | {steps} | " + " | ".join(cells) + " |")
        lines.append("")
    prov = document["provenance"]
    lines.append(f"Code: spiking-attitude {prov['version']}, git `{prov['git_revision']}`.")
    return "\n".join(lines) + "\n"


def budget_table(study: StudyConfig, document: dict[str, Any]) -> list[str]:
    """Markdown lines: throughput and the validation ratios at each CPU-minute mark, per run."""
    from experiments import budget as fixed_budget

    b = study.budget
    marks = [f"{m:g}" for m in b.readings]
    lines = [
        f"Every run: {b.cpu_minutes:g} training CPU-minutes (validation and checkpoints not counted). "
        "Validation attitude / rate RMSE over the mean training label's (1.00: no better than a constant), "
        "the last validation at or before each mark; in the last column the lowest validation loss.",
        "",
        "| run | frames per CPU-s | steps | CPU-min | "
        + " | ".join(f"at {m} CPU-min" for m in marks)
        + " | best (CPU-min) |",
        "|---|---|---|---|" + "---|" * len(marks) + "---|",
    ]
    for name, run in document["runs"].items():
        t = run.get("throughput") or {}
        cells = []
        for m in marks:
            r = (run.get("readings") or {}).get(m)
            cells.append("-" if r is None else fixed_budget.ratio_pair(r))
        best = run.get("best_validation")
        best_cell = (
            "-"
            if not best or "attitude_ratio" not in best
            else f"{fixed_budget.ratio_pair(best)} ({best['cpu_s'] / 60:.0f})"
        )
        lines.append(
            f"| `{name}` | {t.get('frames_per_cpu_s', float('nan')):.0f} | {t.get('steps', '-')} | "
            f"{t.get('cpu_minutes', float('nan')):.0f} | " + " | ".join(cells) + f" | {best_cell} |"
        )
    lines += ["", "![validation ratio against CPU-minutes](study_curves.png)", ""]
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study", type=Path, help="study file (YAML)")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--max-steps", type=int, default=None, help="train every run for N steps only")
    parser.add_argument("--only", nargs="+", default=None, help="run only these runs of the study")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    args = parser.parse_args(argv)
    try:
        if args.max_steps is not None and args.max_steps < 1:
            raise InputError(None, "--max-steps", "a positive number of steps", str(args.max_steps))
        document = run_study(args.study, args.out, args.max_steps, args.only, not args.no_progress)
    except InputError as err:
        print(f"run_study: error: {err}", file=sys.stderr)
        return 2
    print(f"wrote {args.out / 'study.md'} ({len(document['runs'])} runs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
