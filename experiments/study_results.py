"""The paper's studies as committed results: a finished study folder collected into
``experiments/results/<kind>.json``, and the sections of ``docs/results.md`` rendered from those files.

    python experiments/study_results.py collect studies/network_comparison_recipe_cpu \
        --study experiments/studies/network_comparison_recipe_cpu.yaml --kind table1 \
        --out experiments/results/table1.json
    python experiments/study_results.py render --doc docs/results.md          # rewrite its sections and plots
    python experiments/study_results.py render --doc docs/results.md --check  # exit 1 if they differ

``collect`` reads what ``experiments/run_study.py`` left in a study folder (``study.json``, each run's
recorded ``config.yaml`` and ``provenance.json``) and writes one JSON file with the scale (training
data, resolution, CPU budget), the recipe (the optimiser section every run shared), the test files,
the commands, the machine, and per run its network, seed, steps, validation readings and the held-out
figures with the keys of ``metrics.json``. ``render`` replaces every block of the document between
``<!-- results: KIND -->`` and ``<!-- end results: KIND -->`` with the tables and findings made from
``experiments/results/KIND.json``.

Design choices:
- **The report is made, not written**: the numbers in the docs are the committed JSON's, and the test
  suite checks (``--check``) that the document is what this script renders, so a table cannot drift
  from its data.
- **A finding needs spread**: each of the paper's findings is a comparison of two networks on one
  figure; it counts as reproduced only where both have at least :data:`MIN_SEEDS` training seeds and
  their ranges (min to max over seeds) do not overlap in the paper's direction (or, for "about the
  same", do overlap). With fewer seeds the line says which way the numbers point and that this is not
  yet a finding.
- **No machine's absolute paths**: paths in the JSON are relative to the repository root, and the
  machine is described by its CPU model and instruction sets, not its host name.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import statistics
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from experiments.budget import ratio_pair
from experiments.run_study import read_study, resolve_test_sets, seed_variant
from spiking_attitude.errors import InputError
from spiking_attitude.provenance import REPOSITORY_ROOT
from spiking_attitude.train.run_dir import write_text_atomic

MIN_SEEDS = 3
SIMILAR_WITHIN = 0.1  # with fewer seeds, "about the same" means means within 10 % of each other
KINDS = ("table1", "fov", "resolution")
TRAINING_SCENE = "arena"  # the unseen part of the scene the networks were trained in
INCREASE = "_increase"  # a figure name ending in it: the relative increase from the training scene

# The paper's Table 1 (real flights, unseen part of its training arena, half resolution).
PAPER_TABLE1 = {
    "vision": {
        "attitude_rmse_deg": 1.51,
        "attitude_masd_deg": 0.27,
        "rate_rmse_dps": 10.65,
        "rate_masd_dps": 2.57,
    },
    "vision_motor": {
        "attitude_rmse_deg": 1.64,
        "attitude_masd_deg": 0.31,
        "rate_rmse_dps": 9.57,
        "rate_masd_dps": 2.47,
    },
    "vision_gyro": {
        "attitude_rmse_deg": 1.47,
        "attitude_masd_deg": 0.31,
        "rate_rmse_dps": 4.01,
        "rate_masd_dps": 2.36,
    },
    "vision_ff": {
        "attitude_rmse_deg": 2.17,
        "attitude_masd_deg": 1.00,
        "rate_rmse_dps": 18.65,
        "rate_masd_dps": 5.82,
    },
    "vision_snn": {
        "attitude_rmse_deg": 2.17,
        "attitude_masd_deg": 0.52,
        "rate_rmse_dps": 15.03,
        "rate_masd_dps": 4.04,
    },
}
PAPER_NAMES = {
    "vision": "Vision",
    "vision_motor": "VisionMotor",
    "vision_gyro": "VisionGyro",
    "vision_ff": "VisionFF",
    "vision_snn": "VisionSNN",
}


@dataclass(frozen=True)
class Finding:
    """One of the paper's findings as a comparison of two variants (study rows, their seed rows
    pooled): ``a`` RELATION ``b`` on ``figure`` in ``test_set`` (``fc`` labels). A figure ending in
    ``_increase`` is the relative increase of that figure from the training scene (``arena``)."""

    text: str
    a: str
    relation: str  # "higher", "lower" or "similar"
    b: str
    figure: str
    test_set: str = "arena"


TABLE1_FINDINGS = (
    Finding(
        "Memory matters: VisionFF's attitude error is higher than Vision's",
        "vision_ff",
        "higher",
        "vision",
        "attitude_rmse_deg",
    ),
    Finding(
        "Memory matters for the rate too: VisionFF's rate error is higher than Vision's",
        "vision_ff",
        "higher",
        "vision",
        "rate_rmse_dps",
    ),
    Finding(
        "Without memory the output is noisier: VisionFF's attitude MASD is higher than Vision's",
        "vision_ff",
        "higher",
        "vision",
        "attitude_masd_deg",
    ),
    Finding(
        "A gyroscope input lowers the rate error: VisionGyro's below Vision's",
        "vision_gyro",
        "lower",
        "vision",
        "rate_rmse_dps",
    ),
    Finding(
        "A gyroscope input leaves attitude about where it is: VisionGyro's about Vision's",
        "vision_gyro",
        "similar",
        "vision",
        "attitude_rmse_deg",
    ),
    Finding(
        "Motor commands add little: VisionMotor's attitude error about Vision's",
        "vision_motor",
        "similar",
        "vision",
        "attitude_rmse_deg",
    ),
    Finding(
        "The spiking network pays in attitude: VisionSNN's error is higher than Vision's",
        "vision_snn",
        "higher",
        "vision",
        "attitude_rmse_deg",
    ),
    Finding(
        "The spiking network pays in rate: VisionSNN's error is higher than Vision's",
        "vision_snn",
        "higher",
        "vision",
        "rate_rmse_dps",
    ),
)


# The paper's field-of-view study (its Fig. 5) as comparisons of the rows of
# experiments/studies/field_of_view_recipe_cpu.yaml: `full` (the whole view), `crop` (a centre crop
# without the horizon-like cues of the periphery), `crop_ff` (that crop without memory).
HORIZON_SCENES = ("arena", "office", "outdoor")
NEW_SCENES = ("office", "outdoor", "poster")
IN_SCENE = {
    "arena": "in the arena",
    "office": "in the office",
    "outdoor": "outdoors",
    "poster": "on the poster",
}
FOV_FINDINGS = (
    *(
        Finding(
            f"Where horizon-like cues exist the whole view wins: {IN_SCENE[scene]} the crop's attitude "
            "error is higher than the full view's",
            "crop",
            "higher",
            "full",
            "attitude_rmse_deg",
            scene,
        )
        for scene in HORIZON_SCENES
    ),
    Finding(
        "On the rotation-only poster the crop wins: its attitude error is lower than the full view's",
        "crop",
        "lower",
        "full",
        "attitude_rmse_deg",
        "poster",
    ),
    *(
        Finding(
            f"The crop's error grows less away from the training scene: its relative attitude increase "
            f"from the arena to the {scene} scene is lower than the full view's",
            "crop",
            "lower",
            "full",
            "attitude_rmse_deg" + INCREASE,
            scene,
        )
        for scene in NEW_SCENES
    ),
    *(
        Finding(
            f"The crop without memory is poor: {IN_SCENE[scene]} its attitude error is higher than the "
            "crop's with memory",
            "crop_ff",
            "higher",
            "crop",
            "attitude_rmse_deg",
            scene,
        )
        for scene in (TRAINING_SCENE, *NEW_SCENES)
    ),
)


# The paper's resolution study (its Fig. 4) as comparisons of the rows of
# experiments/studies/resolution_recipe_cpu.yaml: `half` (320x240, the paper's) and `quarter`
# (160x120). A delay figure is the mean over roll and pitch of the time shift that maximises the
# correlation of the prediction with the label (spiking_attitude.evaluate.metrics).
RESOLUTION_FINDINGS = (
    Finding(
        "Quarter resolution predicts later: its attitude delay is longer than half's",
        "quarter",
        "higher",
        "half",
        "attitude_delay_ms",
    ),
    Finding(
        "Quarter resolution predicts the rate later: its rate delay is longer than half's",
        "quarter",
        "higher",
        "half",
        "rate_delay_ms",
    ),
    Finding(
        "Quarter resolution costs accuracy: its attitude error is higher than half's",
        "quarter",
        "higher",
        "half",
        "attitude_rmse_deg",
    ),
    Finding(
        "Quarter resolution costs rate accuracy: its rate error is higher than half's",
        "quarter",
        "higher",
        "half",
        "rate_rmse_dps",
    ),
    Finding(
        "Half and full resolution are close: full's attitude error about half's",
        "full",
        "similar",
        "half",
        "attitude_rmse_deg",
    ),
)
DELAY_FIGURES = {"attitude_delay_ms": "attitude", "rate_delay_ms": "rate"}
AXES = ("roll", "pitch")
CHANNELS = {"attitude": (0, 1), "rate": (2, 3)}  # columns of predictions.npz: roll, pitch, p, q


# --------------------------------------------------------------------------------------------- collect


def _relative(path: Path | str) -> str:
    """``path`` relative to the repository root where it lies inside it, else to the working folder."""
    resolved = Path(path).resolve()
    try:
        return resolved.relative_to(REPOSITORY_ROOT).as_posix()
    except ValueError:
        return os.path.relpath(resolved, Path.cwd())


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), or ``unknown``."""
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


def correlation_curves(eval_dir: Path, window_ms: float) -> dict[str, Any]:
    """Pearson correlation of the ``fc`` label at ``t`` with the prediction at ``t + shift`` over the
    delay search range, pooled over the test set's sequences (``predictions.npz`` of an evaluation),
    per axis: ``{"shift_ms": [...], "attitude": {"roll": [...], "pitch": [...]}, "rate": {...}}``."""
    import numpy as np

    from spiking_attitude.evaluate.metrics import prediction_delay

    path = eval_dir / "predictions.npz"
    if not path.is_file():
        raise InputError(path, None, "the evaluation's predictions (evaluate writes predictions.npz)", "none")
    with np.load(path) as arrays:
        names = sorted({key.split("/")[0] for key in arrays.files})
        missing = [n for n in names if f"{n}/fc_deg" not in arrays.files]
        if missing:
            raise InputError(path, f"{missing[0]}/fc_deg", "the fc labels of every sequence", "none")
        labels = {n: arrays[f"{n}/fc_deg"] for n in names}
        predictions = {n: arrays[f"{n}/prediction_deg"] for n in names}
    curves: dict[str, Any] = {"shift_ms": []}  # the shifts first, as the curves' x axis
    for quantity, columns in CHANNELS.items():
        curves[quantity] = {}
        for axis, column in zip(AXES, columns, strict=True):
            search = prediction_delay(  # evaluate's own search: the curve whose argmax is its delay
                [labels[n][:, column] for n in names], [predictions[n][:, column] for n in names], window_ms
            )
            curves["shift_ms"] = [float(s) for s in search.shifts_ms]
            curves[quantity][axis] = [
                round(float(c), 5) if np.isfinite(c) else None for c in search.correlation
            ]
    return curves


def collect(study_dir: Path, study_file: Path, kind: str) -> dict[str, Any]:
    """The results document of a finished study folder (see the module docstring)."""
    from spiking_attitude.provenance import provenance

    document_path = study_dir / "study.json"
    if not document_path.is_file():
        raise InputError(document_path, None, "the study.json of a finished run_study.py", "no such file")
    study = read_study(study_file)
    document = json.loads(document_path.read_text(encoding="utf-8"))
    if document.get("study") != study.name:
        raise InputError(
            document_path, "study", f"the study {study.name!r} of {study_file}", document.get("study")
        )
    sets = resolve_test_sets(study, study_file)
    runs, configs = [], []
    for name, run in document["runs"].items():
        run_dir = study_dir / "runs" / name
        config_path = run_dir / "config.yaml"
        if not config_path.is_file():
            raise InputError(config_path, None, "the run's recorded config", "no such file")
        config = yaml.safe_load(config_path.read_text(encoding="utf-8"))
        run_provenance = json.loads((run_dir / "provenance.json").read_text(encoding="utf-8"))
        planned = config["optim"].get("max_steps")
        if planned is not None and run["trained_steps"] < planned:  # still training, or stopped
            raise InputError(
                run_dir / "last.pt",
                "trained_steps",
                f"a finished run ({planned} steps)",
                run["trained_steps"],
            )
        missing = [s for s in sets if s not in run["test"]]
        if missing:
            raise InputError(study_dir / "eval" / name, missing[0], "an evaluation of every test set", "none")
        configs.append(config)
        runs.append(
            {
                "run": name,
                "variant": seed_variant(study, study_file, name),
                "network": config["model"]["name"],
                "options": config["model"].get("options", {}),
                "seed": config["run"]["seed"],
                "git_revision": run_provenance.get("git_revision"),
                "precision": run_provenance.get("precision", {}).get("autocast"),
                "cpu_features": run_provenance.get("precision", {}).get("cpu_features"),
                "trained_steps": run["trained_steps"],
                "checkpoint_step": run["step"],
                "throughput": run.get("throughput"),
                "validation": {"readings": run.get("readings"), "best": run.get("best_validation")},
                "test": run["test"],
            }
        )
        if kind == "resolution":  # the paper's Fig. 4: correlation against time shift
            window_ms = config["data"].get("window_us", 5000) / 1000.0
            runs[-1]["correlation"] = correlation_curves(
                study_dir / "eval" / name / TRAINING_SCENE, window_ms
            )
    if not runs:
        raise InputError(document_path, "runs", "at least one finished run", "none")
    first = configs[0]
    shared_optim = {
        k: v
        for k, v in first["optim"].items()
        if k != "max_steps" and all(c["optim"].get(k) == v for c in configs)
    }
    return {
        "kind": kind,
        "study": study.name,
        "study_file": _relative(study_file),
        "description": study.description,
        "scale": {
            "training_splits": _relative(study_dir / "runs" / runs[0]["run"] / first["data"]["splits"])
            if first["data"].get("splits")
            else None,
            "resolution": first["model"].get("options", {}).get("resolution"),
            "budget": document.get("budget"),
            "initial_weights": first["model"].get("init"),
        },
        "recipe": {"base": _relative(study_file.parent / study.base), "optim": shared_optim},
        "test_sets": {name: [_relative(f) for f in files] for name, files in sets.items()},
        "commands": [
            f"python experiments/run_study.py {_relative(study_file)} --out {_relative(study_dir)}",
            f"python experiments/study_results.py collect {_relative(study_dir)} --study "
            f"{_relative(study_file)} --kind {kind} --out experiments/results/{kind}.json",
            "python experiments/study_results.py render --doc docs/results.md",
        ],
        "machine": {"cpu_model": cpu_model(), "threads": study.threads},
        "provenance": {k: v for k, v in provenance().items() if k not in ("command", "created")},
        "runs": sorted(runs, key=lambda r: (list(study.runs).index(r["variant"]), r["seed"])),
    }


# ---------------------------------------------------------------------------------------------- render


def _by_variant(results: dict[str, Any]) -> dict[str, list[dict[str, Any]]]:
    """The runs grouped by the study row they repeat (a row and its seed rows), in study order."""
    grouped: dict[str, list[dict[str, Any]]] = {}
    for run in results["runs"]:
        grouped.setdefault(run["variant"], []).append(run)
    return grouped


def _values(runs: list[dict[str, Any]], test_set: str, figure: str) -> list[float]:
    """``figure`` against the ``fc`` labels, one value per run; ``<figure>_increase`` is its relative
    increase from the training scene, ``figure(test_set) / figure(arena) - 1``."""
    if figure.endswith(INCREASE):
        base = figure[: -len(INCREASE)]
        return [
            run["test"][test_set]["fc"][base] / run["test"][TRAINING_SCENE]["fc"][base] - 1.0 for run in runs
        ]
    return [_figure(run["test"][test_set]["fc"], figure) for run in runs]


def _figure(block: dict[str, Any], figure: str) -> float:
    """A figure of one evaluation block; a delay figure is the mean of its roll and pitch delays (NaN
    where a prediction is constant and has no delay)."""
    if figure not in DELAY_FIGURES:
        return block[figure]
    delays = [block["per_axis"][axis]["delay_ms"][DELAY_FIGURES[figure]] for axis in AXES]
    return math.nan if None in delays else statistics.fmean(delays)


def _ratio_values(runs: list[dict[str, Any]], test_set: str, figure: str) -> list[float]:
    """``figure`` over the mean-label predictor's, one value per run."""
    return [
        run["test"][test_set]["fc"][figure] / run["test"][test_set]["fc"]["reference"][figure] for run in runs
    ]


def _spread(values: list[float], digits: int) -> str:
    """One value, or the mean with the range over seeds."""
    if len(values) == 1:
        return f"{values[0]:.{digits}f}"
    low, high = min(values), max(values)
    dash = " to " if low < 0 else "-"  # "[-32.5 to 15.0]", not "[-32.5-15.0]"
    return f"{statistics.fmean(values):.{digits}f} [{low:.{digits}f}{dash}{high:.{digits}f}]"


def _overlap(a: list[float], b: list[float]) -> bool:
    return min(a) <= max(b) and min(b) <= max(a)


def finding_outcome(finding: Finding, grouped: dict[str, list[dict[str, Any]]]) -> str:
    """The outcome line of ``finding`` from the runs grouped by variant (the paper's numbers where
    its Table 1 has them)."""
    if finding.a not in grouped or finding.b not in grouped:
        missing = finding.a if finding.a not in grouped else finding.b
        return f"not testable here: `{missing}` was not run"
    needed = (finding.test_set, TRAINING_SCENE) if finding.figure.endswith(INCREASE) else (finding.test_set,)
    for scene in needed:
        if any(scene not in run["test"] for run in grouped[finding.a] + grouped[finding.b]):
            return f"not testable here: the study has no `{scene}` test set"
    a = _values(grouped[finding.a], finding.test_set, finding.figure)
    b = _values(grouped[finding.b], finding.test_set, finding.figure)
    if any(math.isnan(v) for v in a + b):
        return "not testable here: a run's prediction is constant (no delay)"
    digits = 1 if finding.figure in DELAY_FIGURES else 2  # delays: means of 5 ms steps
    numbers = f"ours {_spread(a, digits)} against {_spread(b, digits)}"
    paper_a = PAPER_TABLE1.get(finding.a, {}).get(finding.figure)
    paper_b = PAPER_TABLE1.get(finding.b, {}).get(finding.figure)
    if paper_a is not None and paper_b is not None:
        numbers += f"; paper {paper_a:.2f} against {paper_b:.2f}"
    seeds = min(len(a), len(b))
    if seeds < MIN_SEEDS:  # which way the numbers point, not a verdict
        ratio = statistics.fmean(a) / statistics.fmean(b)
        points = "higher" if ratio > 1.0 else "lower"
        if finding.relation == "similar" and abs(ratio - 1.0) <= SIMILAR_WITHIN:
            points = "similar"
        direction = "as in the paper" if points == finding.relation else "not as in the paper"
        plural = "s" if seeds != 1 else ""
        return (
            f"not yet a finding ({seeds} seed{plural}, {MIN_SEEDS} needed): {points} ({direction}), {numbers}"
        )
    if finding.relation == "similar":
        verdict = (
            "reproduced (the ranges overlap)" if _overlap(a, b) else "not reproduced (the ranges are apart)"
        )
    elif _overlap(a, b):
        verdict = "not reproduced (the ranges overlap)"
    else:
        higher = min(a) > max(b)
        verdict = (
            "reproduced" if higher == (finding.relation == "higher") else "not reproduced (the other way)"
        )
    return f"{verdict} over {seeds} seeds: {numbers}"


def _error_cell(runs: list[dict[str, Any]], test_set: str, figure: str, digits: int) -> str:
    """RMSE with its ratio to the mean label's in brackets."""
    ratio = _spread(_ratio_values(runs, test_set, figure), 2)
    return f"{_spread(_values(runs, test_set, figure), digits)} ({ratio})"


def _ratio_cell(runs: list[dict[str, Any]], test_set: str) -> str:
    attitude = _spread(_ratio_values(runs, test_set, "attitude_rmse_deg"), 2)
    return f"{attitude} / {_spread(_ratio_values(runs, test_set, 'rate_rmse_dps'), 2)}"


def _paper_cell(network: str, rmse: str, masd: str) -> str:
    paper = PAPER_TABLE1.get(network)
    return f"{paper[rmse]:.2f} / {paper[masd]:.2f}" if paper else "-"


def _header(results: dict[str, Any]) -> list[str]:
    scale, optim = results["scale"], results["recipe"]["optim"]
    budget = scale.get("budget") or {}
    seeds = sorted({run["seed"] for run in results["runs"]})
    start = "from scratch" if not scale.get("initial_weights") else f"from {scale['initial_weights']}"
    precisions = ", ".join(sorted({str(run["precision"]) for run in results["runs"]}))
    tests = ", ".join(f"{name} ({len(files)} files)" for name, files in results["test_sets"].items())
    if budget:
        size = f"{budget.get('cpu_minutes', 0):g} training CPU-minutes per run ({start})"
    else:  # a fixed number of steps: the same training for every run, not the same CPU time
        steps = ", ".join(str(n) for n in sorted({run["trained_steps"] for run in results["runs"]}))
        size = (
            f"{steps} optimiser steps per run ({start}; the same steps for every row, not the same CPU time)"
        )
    resolutions = list(dict.fromkeys(str(run["options"].get("resolution")) for run in results["runs"]))
    resolution = " and ".join(resolutions) + " resolution" + (" (per row)" if len(resolutions) > 1 else "")
    return [
        f"Study `{results['study']}` (`{results['study_file']}`): {results['description']}",
        "",
        f"- Scale: {size}, "
        f"{resolution}, trained on `{scale.get('training_splits')}`; "
        f"training seed{'s' if len(seeds) != 1 else ''} {', '.join(map(str, seeds))}.",
        f"- Recipe: `{results['recipe']['base']}` (peak lr {optim.get('lr')}, "
        f"schedule {optim.get('schedule')}, batch {optim.get('batch_size')}).",
        f"- Machine: {results['machine']['cpu_model']}, {results['machine']['threads']} torch thread "
        f"per run, autocast {precisions}; collected at git `{results['provenance']['git_revision'][:12]}`.",
        f"- Test: {tests}, whole sequences without reset.",
        "- Made by (not run by the docs tests: hours of training):",
        "",
        "<!-- check: not-run -->",
        "```bash",
        *results["commands"],
        "```",
    ]


def _training_table(
    results: dict[str, Any], grouped: dict[str, list[dict[str, Any]]], column: str = "network"
) -> list[str]:
    marks = list(results["runs"][0]["validation"]["readings"] or {})  # CPU-minute marks, as str
    if results["scale"].get("budget"):
        intro = (
            "Training: optimiser steps the budget bought, the training CPU-minutes they took, frames per "
            "training CPU-second, and the validation (flights of the training pool, attitude / rate ratio) "
            "at each CPU-minute mark. The steps come from one CPU-time calibration per row, which its seed "
            "rows share (the same schedule), so a run beside more or less load than the calibration spends "
            "more or fewer CPU-minutes than the budget; `-`: no validation near that mark (the run ended "
            "before it)."
        )
    else:
        intro = (
            "Training: the optimiser steps (the same for every run), the training CPU-minutes they took, "
            "frames per training CPU-second and the best validation loss (flights of the training pool)."
        )
    lines = [
        intro,
        "",
        f"| {column} | seed | steps | CPU-min | frames per CPU-s | "
        + "".join(f"validation at {float(m):g} CPU-min | " for m in marks)
        + "best validation loss (step) |",
        "|---|---|---|---|---|" + "---|" * len(marks) + "---|",
    ]
    for variant, runs in grouped.items():
        for run in runs:
            readings = run["validation"]["readings"] or {}
            cells = [ratio_pair(readings[m]) if readings.get(m) else "-" for m in marks]
            best = run["validation"]["best"]
            cells.append("-" if not best else f"{best['loss']:.4f} ({int(best['step'])})")
            throughput = run.get("throughput") or {}
            frames, minutes = throughput.get("frames_per_cpu_s", 0.0), throughput.get("cpu_minutes", 0.0)
            lines.append(
                f"| `{variant}` | {run['seed']} | {run['trained_steps']} | {minutes:.0f} | {frames:.0f} | "
                + " | ".join(cells)
                + " |"
            )
    return lines


def render_table1(results: dict[str, Any]) -> str:
    """The network comparison: arena beside the paper's Table 1, training, unseen scenes, findings."""
    grouped = _by_variant(results)
    lines = [
        *_header(results),
        "",
        "Arena (unseen east part), against `fc` labels. RMSE in deg and deg/s, in brackets the ratio to "
        "the mean training label's RMSE; where a network has several seeds: mean [min-max].",
        "",
        "| network | seeds | paper: att. RMSE / MASD | paper: rate RMSE / MASD "
        "| ours: att. RMSE (ratio) | att. MASD | ours: rate RMSE (ratio) | rate MASD |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for network, runs in grouped.items():
        lines.append(
            f"| {PAPER_NAMES.get(network, network)} (`{network}`) | {len(runs)} "
            f"| {_paper_cell(network, 'attitude_rmse_deg', 'attitude_masd_deg')} "
            f"| {_paper_cell(network, 'rate_rmse_dps', 'rate_masd_dps')} "
            f"| {_error_cell(runs, 'arena', 'attitude_rmse_deg', 2)} "
            f"| {_spread(_values(runs, 'arena', 'attitude_masd_deg'), 2)} "
            f"| {_error_cell(runs, 'arena', 'rate_rmse_dps', 1)} "
            f"| {_spread(_values(runs, 'arena', 'rate_masd_dps'), 1)} |"
        )
    lines += ["", *_training_table(results, grouped)]
    others = [name for name in results["test_sets"] if name != "arena"]
    if others:
        lines += [
            "",
            "Unseen scenes: attitude / rate RMSE ratio to the mean training label's (`fc` labels).",
            "",
            "| network | " + " | ".join(others) + " |",
            "|---|" + "---|" * len(others),
        ]
        for network, runs in grouped.items():
            lines.append(f"| `{network}` | " + " | ".join(_ratio_cell(runs, s) for s in others) + " |")
    lines += ["", *_findings("arena, `fc`", "network", TABLE1_FINDINGS, grouped)]
    return "\n".join(lines)


def _findings(where: str, row: str, findings: tuple[Finding, ...], grouped: dict[str, Any]) -> list[str]:
    """The findings' rule and one outcome line per finding."""
    return [
        f"The paper's findings ({where}): reproduced only with {MIN_SEEDS} or more training seeds per "
        f"{row} and ranges (min to max) apart in the paper's direction.",
        "",
        *(f"- {finding.text}: {finding_outcome(finding, grouped)}." for finding in findings),
    ]


def _variant_label(runs: list[dict[str, Any]]) -> str:
    """``network`` and, where the runs see a centre crop, its size."""
    crop = runs[0]["options"].get("crop")
    return f"`{runs[0]['network']}`" + (f", crop {crop[0]}x{crop[1]}" if crop else ", whole view")


FIGURES = ("attitude_rmse_deg", "rate_rmse_dps")


def _markdown_table(header: list[str], rows: list[list[str]]) -> list[str]:
    return [
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
        *("| " + " | ".join(row) + " |" for row in rows),
    ]


def _reference_increase(run: dict[str, Any], scene: str, figure: str) -> float:
    """The mean-label predictor's relative increase of ``figure`` from the training scene to ``scene``."""
    reference = run["test"][scene]["fc"]["reference"][figure]
    return reference / run["test"][TRAINING_SCENE]["fc"]["reference"][figure] - 1.0


def render_fov(results: dict[str, Any]) -> str:
    """The field-of-view study: errors per scene and variant, their increase from the training scene,
    the plot, training, findings."""
    grouped = _by_variant(results)
    scenes = list(results["test_sets"])
    new_scenes = [s for s in scenes if s != TRAINING_SCENE]
    lines = [*_header(results), ""]
    for figure, unit, digits in (("attitude_rmse_deg", "deg", 2), ("rate_rmse_dps", "deg/s", 1)):
        what = "Attitude" if figure.startswith("attitude") else "Rate"
        lines += [
            f"{what} RMSE in {unit} against `fc` labels per scene (the arena's is its unseen east part), "
            "in brackets the ratio to the mean training label's; where a row has several seeds: mean "
            "[min-max].",
            "",
            *_markdown_table(
                ["row", "network, view", "seeds", *scenes],
                [
                    [f"`{variant}`", _variant_label(runs), str(len(runs))]
                    + [_error_cell(runs, scene, figure, digits) for scene in scenes]
                    for variant, runs in grouped.items()
                ],
            ),
            "",
        ]
    if TRAINING_SCENE in scenes and new_scenes:
        lines += [
            f"Relative increase from the training scene ({TRAINING_SCENE}), attitude / rate RMSE: "
            "`0.50` is 50 % more error than in the arena. The last row is a constant prediction's (the "
            "mean training label): a row near it has learnt little, however small its increase.",
            "",
        ]
        rows = [
            [f"`{variant}`"]
            + [
                " / ".join(_spread(_values(runs, scene, f + INCREASE), 2) for f in FIGURES)
                for scene in new_scenes
            ]
            for variant, runs in grouped.items()
        ]
        rows.append(
            ["mean training label"]
            + [
                " / ".join(f"{_reference_increase(results['runs'][0], scene, f):.2f}" for f in FIGURES)
                for scene in new_scenes
            ]
        )
        lines += [*_markdown_table(["row", *new_scenes], rows), ""]
    lines += [
        f"![Attitude and rate RMSE per scene and row]({FIGURE_FOLDER}/fov.png)",
        "",
        *_training_table(results, grouped, column="row"),
        "",
        *_findings("its Fig. 5; attitude, `fc`", "row", FOV_FINDINGS, grouped),
    ]
    return "\n".join(lines)


def _save_figure(fig: Any, path: Path, title: str) -> None:
    """Title, layout and an atomic write of a plot (no software tag: the bytes depend on the data alone)."""
    import matplotlib.pyplot as plt

    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.png")
    fig.savefig(tmp, dpi=110, metadata={"Software": None})
    plt.close(fig)
    os.replace(tmp, path)


def plot_fov(results: dict[str, Any], path: Path) -> None:
    """Bars of attitude and rate RMSE per scene and row (mean over seeds, whiskers min to max), with
    the mean training label's RMSE as a dashed line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grouped = _by_variant(results)
    scenes = list(results["test_sets"])
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    width = 0.8 / max(len(grouped), 1)
    for ax, figure, unit in zip(axes, FIGURES, ("deg", "deg/s"), strict=True):
        for i, (variant, runs) in enumerate(grouped.items()):
            per_scene = [_values(runs, scene, figure) for scene in scenes]
            means = [statistics.fmean(v) for v in per_scene]
            spread = [
                [m - min(v) for m, v in zip(means, per_scene)],
                [max(v) - m for m, v in zip(means, per_scene)],
            ]
            xs = [j + (i - (len(grouped) - 1) / 2) * width for j in range(len(scenes))]
            seeds = f"{len(runs)} seed" + ("s" if len(runs) != 1 else "")
            ax.bar(xs, means, width, yerr=spread, capsize=2, label=f"{variant} ({seeds})")
        for j, scene in enumerate(scenes):
            reference = results["runs"][0]["test"][scene]["fc"]["reference"][figure]
            ax.hlines(
                reference, j - 0.45, j + 0.45, colors="k", linestyles="--", label=None if j else "mean label"
            )
        ax.set_xticks(range(len(scenes)), scenes)
        ax.set_ylabel(f"{'attitude' if figure.startswith('attitude') else 'rate'} RMSE ({unit})")
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=8)
    _save_figure(fig, path, f"study {results['study']}: field of view")


def _delay_cell(runs: list[dict[str, Any]], test_set: str, quantity: str) -> str:
    values = _values(runs, test_set, f"{quantity}_delay_ms")
    return "-" if any(math.isnan(v) for v in values) else _spread(values, 1)


def _peak_cell(runs: list[dict[str, Any]], test_set: str) -> str:
    """Peak correlation, attitude / rate, each the mean over roll and pitch."""
    cells = []
    for quantity in CHANNELS:
        peaks = [
            [run["test"][test_set]["fc"]["per_axis"][axis]["peak_correlation"][quantity] for axis in AXES]
            for run in runs
        ]
        cells.append(
            "-" if any(None in p for p in peaks) else _spread([statistics.fmean(p) for p in peaks], 2)
        )
    return " / ".join(cells)


def _resolution_label(runs: list[dict[str, Any]]) -> str:
    from spiking_attitude.models.inputs import RESOLUTIONS

    name = runs[0]["options"].get("resolution", "half")
    width, height = RESOLUTIONS[name]
    return f"{name}, {width}x{height}"


def render_resolution(results: dict[str, Any]) -> str:
    """The resolution study: error and delay per row in the arena, the correlation plot, the unseen
    scenes, training, findings."""
    grouped = _by_variant(results)
    lines = [
        *_header(results),
        "",
        "Arena (unseen east part), against `fc` labels: RMSE in deg and deg/s (in brackets the ratio to "
        "the mean training label's), the prediction delay in ms (the time shift that maximises the "
        "correlation of prediction and label, at the 5 ms frame step; positive: the prediction lags; "
        "mean of roll and pitch) and the peak correlation; where a row has several seeds: mean "
        "[min-max].",
        "",
        *_markdown_table(
            [
                "row",
                "resolution",
                "seeds",
                "att. RMSE (ratio)",
                "rate RMSE (ratio)",
                "att. delay",
                "rate delay",
                "peak correlation att. / rate",
            ],
            [
                [
                    f"`{variant}`",
                    _resolution_label(runs),
                    str(len(runs)),
                    _error_cell(runs, TRAINING_SCENE, "attitude_rmse_deg", 2),
                    _error_cell(runs, TRAINING_SCENE, "rate_rmse_dps", 1),
                    _delay_cell(runs, TRAINING_SCENE, "attitude"),
                    _delay_cell(runs, TRAINING_SCENE, "rate"),
                    _peak_cell(runs, TRAINING_SCENE),
                ]
                for variant, runs in grouped.items()
            ],
        ),
        "",
        f"![Correlation against time shift per row]({FIGURE_FOLDER}/resolution.png)",
        "",
    ]
    others = [name for name in results["test_sets"] if name != TRAINING_SCENE]
    if others:
        lines += [
            "Unseen scenes: attitude / rate RMSE ratio to the mean training label's (`fc` labels).",
            "",
            *_markdown_table(
                ["row", *others],
                [
                    [f"`{variant}`", *(_ratio_cell(runs, s) for s in others)]
                    for variant, runs in grouped.items()
                ],
            ),
            "",
        ]
    lines += [
        *_training_table(results, grouped, column="row"),
        "",
        *_findings("its Fig. 4; arena, `fc`", "row", RESOLUTION_FINDINGS, grouped),
    ]
    return "\n".join(lines)


def _axis_mean_curve(per_axis: dict[str, list[float | None]]) -> Any:
    """The mean of the roll and pitch correlation curves; NaN where an axis has none (a constant
    prediction)."""
    import numpy as np

    curves = np.array([[np.nan if c is None else c for c in per_axis[axis]] for axis in AXES])
    return curves.mean(axis=0)


def plot_resolution(results: dict[str, Any], path: Path) -> None:
    """The paper's Fig. 4: correlation of label and shifted prediction against the time shift, attitude
    and rate (mean of roll and pitch), per row the mean over seeds with its range shaded and the mean
    delay marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    grouped = _by_variant(results)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for ax, quantity in zip(axes, CHANNELS, strict=True):
        for variant, runs in grouped.items():
            shifts = np.asarray(runs[0]["correlation"]["shift_ms"])
            per_run = np.array([_axis_mean_curve(r["correlation"][quantity]) for r in runs])
            mean = per_run.mean(axis=0)
            seeds = f"{len(runs)} seed" + ("s" if len(runs) != 1 else "")
            (line,) = ax.plot(shifts, mean, label=f"{variant} ({seeds})")
            if len(runs) > 1:
                ax.fill_between(
                    shifts, per_run.min(axis=0), per_run.max(axis=0), color=line.get_color(), alpha=0.2
                )
            delay = _values(runs, TRAINING_SCENE, f"{quantity}_delay_ms")
            if not any(math.isnan(d) for d in delay):
                ax.axvline(statistics.fmean(delay), color=line.get_color(), linestyle=":", linewidth=1)
        ax.axvline(0.0, color="k", linewidth=0.5)
        ax.set_xlabel("time shift of the prediction (ms)")
        ax.set_ylabel(f"correlation, {quantity} (roll, pitch mean)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    _save_figure(fig, path, f"study {results['study']}: correlation against time shift, arena")


FIGURE_FOLDER = "img"  # the plots of a document lie in this folder beside it
RENDERERS = {"table1": render_table1, "fov": render_fov, "resolution": render_resolution}
PLOTTERS = {"fov": plot_fov, "resolution": plot_resolution}
BLOCK = re.compile(
    r"(<!-- results: (?P<kind>[a-z0-9_]+) -->\n)(?P<body>.*?)(<!-- end results: (?P=kind) -->)", re.S
)
START = re.compile(r"<!-- results: ([a-z0-9_]+) -->")


def render_document(text: str, results_dir: Path, doc: Path) -> str:
    """``text`` with every results block replaced by the rendering of its JSON."""

    def replace(match: re.Match) -> str:
        kind = match.group("kind")
        if kind not in RENDERERS:
            raise InputError(doc, f"results: {kind}", f"one of {', '.join(RENDERERS)}", kind)
        return match.group(1) + RENDERERS[kind](_read_results(results_dir, kind, doc)) + "\n" + match.group(4)

    blocks = [m.group("kind") for m in BLOCK.finditer(text)]
    for kind in START.findall(text):
        if kind not in blocks:
            raise InputError(doc, f"results: {kind}", f"an end marker <!-- end results: {kind} -->", "none")
    return BLOCK.sub(replace, text)


def plot_paths(text: str, doc: Path) -> dict[str, Path]:
    """The plot file of each results block of ``text`` that has a plot, by kind."""
    kinds = [m.group("kind") for m in BLOCK.finditer(text)]
    return {kind: doc.parent / FIGURE_FOLDER / f"{kind}.png" for kind in kinds if kind in PLOTTERS}


def _read_results(results_dir: Path, kind: str, doc: Path) -> dict[str, Any]:
    path = results_dir / f"{kind}.json"
    if not path.is_file():
        raise InputError(path, None, f"the collected results of the block {kind!r} in {doc}", "no such file")
    return json.loads(path.read_text(encoding="utf-8"))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    collect_parser = commands.add_parser("collect", help="a finished study folder into a results JSON")
    collect_parser.add_argument("study_dir", type=Path)
    collect_parser.add_argument("--study", type=Path, required=True, help="the study file it was run from")
    collect_parser.add_argument("--kind", choices=KINDS, required=True)
    collect_parser.add_argument("--out", type=Path, required=True)
    render_parser = commands.add_parser("render", help="rewrite the results blocks of a document")
    render_parser.add_argument("--doc", type=Path, required=True)
    render_parser.add_argument("--results", type=Path, default=REPOSITORY_ROOT / "experiments" / "results")
    render_parser.add_argument("--check", action="store_true", help="exit 1 when the document differs")
    args = parser.parse_args(argv)
    try:
        if args.command == "collect":
            results = collect(args.study_dir, args.study, args.kind)
            args.out.parent.mkdir(parents=True, exist_ok=True)
            write_text_atomic(args.out, json.dumps(results, indent=2) + "\n")
            print(f"wrote {args.out} ({len(results['runs'])} runs)")
            return 0
        if not args.doc.is_file():
            raise InputError(args.doc, None, "a Markdown document with results blocks", "no such file")
        text = args.doc.read_text(encoding="utf-8")
        rendered = render_document(text, args.results, args.doc)
        plots = plot_paths(rendered, args.doc)
        if args.check:
            if rendered != text:
                print(
                    f"{args.doc}: its results blocks differ from what {args.results} renders", file=sys.stderr
                )
                return 1
            missing = [str(path) for path in plots.values() if not path.is_file()]
            if missing:
                print(
                    f"{args.doc}: its plot {missing[0]} is missing (render without --check)", file=sys.stderr
                )
                return 1
            return 0
        for kind, path in plots.items():  # the plots first: the page refers to them
            PLOTTERS[kind](_read_results(args.results, kind, args.doc), path)
        if rendered != text:
            write_text_atomic(args.doc, rendered)
        print(f"rendered {args.doc}" + "".join(f", {path}" for path in plots.values()))
        return 0
    except InputError as err:
        print(f"study_results: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
