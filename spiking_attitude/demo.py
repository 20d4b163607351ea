"""The demo behind ``spiking-attitude demo``: simulate, train, evaluate, summarise, in minutes on a CPU.

Stages, each timed and shown with its progress bar, everything under ``out``::

    out/data/        the simulated flights (train, val, test) and their splits.yaml / manifest.json
    out/train.yaml   the training config actually used (the given one, its bases merged, + the splits)
    out/eval_init/   with ``model.init``: the starting weights evaluated on the test flight
    out/run/         the training run (checkpoints, metrics.csv)
    out/eval/        metrics.json, predictions.npz and the figures of the test flight
    out/summary.md   metrics against the mean-label reference, timings, targets, deviations
    out/summary.json the same figures as data

Design choices:
- The dataset and training configs are the files in ``experiments/configs`` (given by the command
  line, which may import ``experiments``; this module may not). The dataset is simulated directly at
  the resolution the model reads (the demo model reads quarter resolution): the simulator's
  resolution is the DVXplorer's pixel enabling, so this is the same data as subsampling a
  half-resolution file, for a quarter of the rendering work.
- When the training config starts from other weights (``model.init``, e.g. the shipped ``vision``),
  those weights are evaluated on the test flight before training, so the summary shows what the
  demo's training added and a fine-tune is never mistaken for learning from scratch.
- ``quick`` runs the same code on a dataset cut to a few seconds per split and a few training steps,
  so the test suite exercises exactly the demo's path.
- Rerunning into the same folder reuses simulated files (the generator skips finished ones) and
  continues a stopped training run from its last.pt.
"""

from __future__ import annotations

import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import yaml

from spiking_attitude.errors import InputError

TIME_TARGET_S = 600.0  # the whole demo, on 2 CPU cores
RATIO_TARGET = 0.5  # attitude RMSE / mean-label reference RMSE
QUICK = {"duration_s": 3.0, "flights": 1, "max_steps": 20, "batch_size": 2}


def _say(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _read_yaml(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise InputError(path, None, "an existing YAML config file")
    data = yaml.safe_load(path.read_text(encoding="utf-8"))
    if not isinstance(data, dict):
        raise InputError(path, None, "a YAML mapping")
    return data


def _read_training_yaml(path: Path) -> dict[str, Any]:
    """A training config with the configs it extends merged in and every file path absolute (the
    demo writes it into another folder)."""
    from spiking_attitude.train.config_tree import absolute_paths, read_config_tree

    data, _ = read_config_tree(path)
    if not isinstance(data, dict):
        raise InputError(path, None, "a YAML mapping")
    return absolute_paths(data, path.resolve().parent)


def dataset_config(path: Path, resolution: str, quick: bool):
    """The demo's dataset config: ``path`` at the model's ``resolution`` (cut short when ``quick``)."""
    from spiking_attitude.sim.dataset import parse_config

    data = _read_yaml(path)
    data["resolution"] = resolution
    source = f"{path} (resolution {resolution})"
    if quick:
        for entries in data.get("splits", {}).values():
            for entry in entries:
                entry["duration_s"] = min(float(entry["duration_s"]), QUICK["duration_s"])
                entry["seeds"] = entry["seeds"][: QUICK["flights"]]
        source = f"{path} (resolution {resolution}, --quick: {QUICK['duration_s']} s per flight)"
    return parse_config(data, source)


def training_config(path: Path, splits: Path, out: Path, quick: bool, seed: int | None = None) -> Path:
    """``out/train.yaml``: the demo's training config pointed at the simulated ``splits``, with
    ``run.seed`` replaced by ``seed`` when given (the flights stay those of the dataset config, so
    seeds compare trainings on the same data)."""
    from spiking_attitude.train.config_tree import relative_paths
    from spiking_attitude.train.run_dir import write_text_atomic

    data = _read_training_yaml(path)
    data.setdefault("data", {})["splits"] = str(splits.resolve())
    if seed is not None:
        data.setdefault("run", {})["seed"] = seed
    if quick:
        data.setdefault("optim", {}).update(
            max_steps=QUICK["max_steps"], epochs=None, batch_size=QUICK["batch_size"]
        )
        data.setdefault("validation", {})["every_steps"] = None
    target = out / "train.yaml"
    data = relative_paths(data, out)  # relative to train.yaml's folder, as a config's paths are
    header = f"# written by spiking-attitude demo from {path.name}\n"
    write_text_atomic(target, header + yaml.safe_dump(data, sort_keys=False))
    return target


def _check_training(config_path: Path, run: Path) -> None:
    """The written training config validates (but for its data files, which the demo is about to
    simulate), and a run folder to continue was started with the same config."""
    from spiking_attitude.train.config import config_defaults, load_config
    from spiking_attitude.train.run_dir import check_run_dir

    config = load_config(config_path, check_data_files=False)
    resume = (run / "last.pt").is_file()
    check_run_dir(run, config.to_plain(), resume, config.source, config_defaults())


def run_demo(
    out: str | os.PathLike[str],
    dataset_yaml: str | os.PathLike[str],
    train_yaml: str | os.PathLike[str],
    quick: bool = False,
    workers: int = 2,
    threads: int | None = None,
    seed: int | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run the stages into ``out`` (four; five when fine-tuning); returns the summary (also written
    as summary.json / .md). Each stage is announced and, when done, timed on stderr; ``progress``
    shows the bars of the stages inside (terminal only) and training's progress lines."""
    from dataclasses import replace

    import torch

    from spiking_attitude.data import load_splits
    from spiking_attitude.evaluate import evaluate_checkpoint
    from spiking_attitude.progress import format_duration
    from spiking_attitude.sim.dataset import generate_dataset
    from spiking_attitude.train import load_config, train

    out = Path(out)
    dataset_yaml, train_yaml = Path(dataset_yaml), Path(train_yaml)
    started = time.perf_counter()
    timings: dict[str, float] = {}
    model = _read_training_yaml(train_yaml).get("model", {})
    resolution = (model.get("options") or {}).get("resolution", "half")
    # Every input is checked before the minutes of simulation: the dataset config, the training
    # config as it will be trained (every field, model.init; the data files come from stage 1) and
    # the run folder it continues, if any.
    dataset = dataset_config(dataset_yaml, resolution, quick)
    load_config(train_yaml, check_data_files=False)  # errors name the given file (or its base)
    out.mkdir(parents=True, exist_ok=True)
    config_path = training_config(train_yaml, out / "data" / "splits.yaml", out, quick, seed)
    _check_training(config_path, out / "run")

    fine_tune = bool(model.get("init"))  # the written train.yaml changes only data.splits
    stages = 5 if fine_tune else 4
    numbers = iter(range(1, stages + 1))

    current = [0]

    def stage() -> str:
        current[0] = next(numbers)
        return f"[{current[0]}/{stages}]"

    def done(key: str, t: float) -> None:
        timings[key] = time.perf_counter() - t
        _say(
            f"[{current[0]}/{stages}] done in {format_duration(timings[key])} "
            f"(demo so far {format_duration(time.perf_counter() - started)})"
        )

    _say(f"{stage()} simulating the demo flights ({dataset_yaml.name}, {resolution}) into {out / 'data'}")
    t = time.perf_counter()
    generate_dataset(dataset, out / "data", workers=workers, progress=progress)
    done("simulate_s", t)

    config = load_config(config_path)
    if not progress:
        config = replace(config, run=replace(config.run, progress=False))
    test = [str(spec.path) for spec in load_splits(out / "data" / "splits.yaml").get("test", [])]
    initial = None
    if fine_tune:
        _say(f"{stage()} evaluating the starting weights {config.model.init} into {out / 'eval_init'}")
        t = time.perf_counter()
        initial = evaluate_checkpoint(
            config.model.init, test, out / "eval_init", threads=threads, progress=progress
        )
        done("evaluate_init_s", t)

    verb = "fine-tuning" if fine_tune else "training"
    _say(f"{stage()} {verb} a {config.model.name} estimator ({train_yaml.name}) into {out / 'run'}")
    t = time.perf_counter()
    threads_before = torch.get_num_threads()
    if threads is not None:
        torch.set_num_threads(threads)
    try:
        result = train(config, out / "run", resume=(out / "run" / "last.pt").is_file())
    finally:
        torch.set_num_threads(threads_before)
    if result.status == "interrupted":
        raise KeyboardInterrupt
    done("train_s", t)

    checkpoint = result.best or result.last
    _say(f"{stage()} evaluating {checkpoint.name} on the test flight(s) into {out / 'eval'}")
    t = time.perf_counter()
    metrics = evaluate_checkpoint(checkpoint, test, out / "eval", threads=threads, progress=progress)
    done("evaluate_s", t)

    _say(f"{stage()} writing {out / 'summary.md'}")
    timings["total_s"] = time.perf_counter() - started
    summary = _summary(out, config, result, metrics, timings, quick, threads, initial)
    _write_summary(out, summary, metrics, config, initial)
    return summary


def _figures(metrics: dict[str, Any]) -> dict[str, Any]:
    return {
        key: metrics[key]
        for key in ("attitude_rmse_deg", "attitude_masd_deg", "rate_rmse_dps", "rate_masd_dps")
    }


def _summary(out, config, result, metrics, timings, quick, threads, initial=None) -> dict[str, Any]:
    import torch

    from spiking_attitude.evaluate.summary import attitude_ratio
    from spiking_attitude.provenance import provenance

    ratio = attitude_ratio(metrics)
    ref = metrics["reference"]
    within_time = timings["total_s"] <= TIME_TARGET_S
    good_enough = ratio is not None and ratio <= RATIO_TARGET
    message = (
        f"demo done in {timings['total_s']:.0f} s: attitude RMSE {metrics['attitude_rmse_deg']:.2f} deg "
        f"(mean-label reference {ref['attitude_rmse_deg']:.2f} deg, ratio {ratio:.2f}), "
        f"rate RMSE {metrics['rate_rmse_dps']:.1f} deg/s (reference {ref['rate_rmse_dps']:.1f}); "
        f"see {out / 'summary.md'}"
    )
    return {
        "quick": quick,
        "timings_s": {k: round(v, 1) for k, v in timings.items()},
        "targets": {
            "time_s": TIME_TARGET_S,
            "time_met": within_time,
            "attitude_ratio": RATIO_TARGET,
            "attitude_ratio_found": ratio,
            "attitude_ratio_met": good_enough,
        },
        "metrics": _figures(metrics),
        "reference": {key: metrics["reference"][key] for key in ("attitude_rmse_deg", "rate_rmse_dps")},
        "initial": None
        if initial is None
        else {
            "checkpoint": config.model.init,
            "metrics": _figures(initial),
            # against this demo's mean training label, the reference the target is judged by
            "attitude_ratio": initial["attitude_rmse_deg"] / ref["attitude_rmse_deg"],
        },
        "seed": config.run.seed,
        "train_steps": result.progress.step,
        "train_frames": result.progress.frames_seen,
        "machine": {
            "cpus": os.cpu_count(),
            "torch_threads": threads or torch.get_num_threads(),
            "platform": platform.platform(),
        },
        "provenance": provenance(),
        "message": message,
    }


def _deviations(config, summary: dict[str, Any]) -> list[str]:
    """Markdown bullets for every way the demo's recipe differs from the paper's."""
    o, d = config.optim, config.data
    lines = []
    if d["resolution"] != "half":
        lines.append(
            f"- {d['resolution'].capitalize()} resolution instead of half (the paper's), so that the "
            "demo trains in minutes on two CPU cores."
        )
    lines.append(
        f"- {summary['train_frames']} training frames ({summary['train_frames'] / 12000:.1f} min of flight, "
        f"{summary['train_steps']} steps of {o.batch_size} slices): a few minutes of data and training."
    )
    if config.model.init is not None:
        lines.append(
            f"- Fine-tuned from `{config.model.init}` (its weights, a fresh optimiser) instead of trained "
            "from scratch: from scratch, a budget of minutes does not beat the mean-label predictor "
            "(`train_demo.yaml`; see docs/log/2026-12-17-estimators-training.md)."
        )
    if o.schedule != "constant":
        lines.append(
            f"- Learning rate on a {o.schedule} schedule ({o.warmup_steps} warm-up steps, peak {o.lr:g}, "
            f"ending at {o.final_lr_fraction:g} of it) instead of a constant 1e-4 "
            "(the CPU recipe: docs/training.md)."
        )
    elif o.lr != 1e-4:
        lines.append(
            f"- Adam with learning rate {o.lr:g} instead of 1e-4: the paper's rate learns too slowly "
            "for this budget."
        )
    if o.grad_clip_norm is not None:
        lines.append(f"- Gradient norm clipped at {o.grad_clip_norm:g} (the paper: no clipping).")
    if config.model.options.get("output_scaling", "none") != "none":
        lines.append(
            "- Outputs standardised by the training labels' mean and standard deviation (the network "
            "predicts z-scores; the paper's predicts radians directly)."
        )
    if config.run.amp:
        lines.append(
            f"- Mixed precision `run.amp: {config.run.amp}` (bfloat16 where the CPU has it natively)."
        )
    return lines


def _starting_point(summary: dict[str, Any], initial: dict[str, Any] | None) -> list[str]:
    """Markdown lines on the weights the training started from (nothing when from scratch)."""
    if initial is None:
        return []
    from spiking_attitude.evaluate.summary import metrics_table

    start = summary["initial"]
    return [
        "## Starting point",
        "",
        f"The training started from `{start['checkpoint']}`. Those weights on the same test flight, before "
        f"this demo's training (attitude ratio {start['attitude_ratio']:.2f} against this demo's "
        "mean training label; the table's reference row uses the mean label of their own training set):",
        "",
        metrics_table(initial, start["checkpoint"]),
        "",
    ]


def _write_summary(out: Path, summary: dict[str, Any], metrics: dict[str, Any], config, initial=None) -> None:
    from spiking_attitude.evaluate.report import write_json
    from spiking_attitude.evaluate.summary import metrics_table
    from spiking_attitude.train.run_dir import write_text_atomic

    write_json(out / "summary.json", summary)
    t, targets = summary["timings_s"], summary["targets"]
    o, d = config.optim, config.data
    figures = sorted(p.name for p in (out / "eval").glob("*.png"))
    prov = summary["provenance"]
    lines = [
        "# spiking-attitude demo"
        + (" (--quick: a smoke test, not the demo's result)" if summary["quick"] else ""),
        "",
        f"A `{config.model.name}` estimator ({d['resolution']} resolution, "
        f"{'crop ' + str(d['crop']) if d['crop'] else 'full field of view'}) trained on simulated arena "
        f"flights and evaluated on an unseen test flight, whole sequence without reset, against the "
        f"flight controller's labels (`fc`, as the paper) and the true state (`gt`).",
        "",
        metrics_table(metrics, config.model.name),
        "",
        "Delay: the shift of the prediction that maximises its Pearson correlation with the label "
        "(positive: the prediction lags).",
        "",
        *_starting_point(summary, initial),
        "## Targets",
        "",
        f"- Time: {t['total_s']:.0f} s in total (target under {targets['time_s']:.0f} s): "
        f"{'met' if targets['time_met'] else 'NOT met'}. Simulation {t['simulate_s']:.0f} s, training "
        f"{t['train_s']:.0f} s ({summary['train_steps']} steps, {summary['train_frames']} frames), "
        f"evaluation and figures {t['evaluate_s']:.0f} s"
        + (f" (and {t['evaluate_init_s']:.0f} s for the starting weights)" if "evaluate_init_s" in t else "")
        + f"; {summary['machine']['cpus']} CPUs, "
        f"{summary['machine']['torch_threads']} torch threads, training seed {summary['seed']}.",
        f"- Attitude RMSE at most {targets['attitude_ratio']:.0%} of the mean-label reference's: "
        + (
            # One decimal, so that a ratio just inside the target does not print as the target itself.
            f"{targets['attitude_ratio_found']:.1%}, {'met' if targets['attitude_ratio_met'] else 'NOT met'}."
            if targets["attitude_ratio_found"] is not None
            else "undefined."
        ),
        "",
        "## How this differs from the paper's recipe",
        "",
        *_deviations(config, summary),
        f"- Same otherwise: slices of {d['slice_frames']} frames, truncated BPTT on windows of "
        f"{d['window_frames']}, MSE with weight {o.attitude_weight:g} on attitude, flips with probability "
        f"{d['flip_left_right']:g} / {d['flip_up_down']:g}, polarity flip {d['flip_polarity']:g}.",
        "",
        "## Files",
        "",
        "- `train.yaml`, `run/` (checkpoints `best.pt`, `last.pt`, `metrics.csv`), `eval/metrics.json`",
        "- Figures: " + ", ".join(f"[{name}](eval/{name})" for name in figures),
        "",
        f"![traces](eval/{next((f for f in figures if f.startswith('traces_')), 'traces.png')})",
        "",
        f"Code: spiking-attitude {prov['version']}, git `{prov['git_revision']}`.",
        "",
    ]
    write_text_atomic(out / "summary.md", "\n".join(lines))
