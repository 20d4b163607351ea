"""Accuracy and firing of a Speck network's chip part in 8-bit integers against float, on flights.

    python experiments/speck_quantization.py CHECKPOINT --data data/heldout_quarter --out DIR

For every test split of the held-out dataset (``splits.yaml``) it runs the float model and its
integer twin (``deployment.speck.quantize.integer_model``: the chip layers' 8-bit weights and
16-bit thresholds and floors, the host parts unchanged), each over whole sequences from a reset, and
writes ``DIR/quantization.json`` and ``DIR/quantization.md``: RMSE / MASD of each (pooled over the
split's flights, ``fc`` labels, as ``evaluate``), the mean-label reference, and per chip layer the
spikes per neuron and step of each and their difference (the largest named).

Design choices:
- The integer model, not ``sinabs.backend.dynapcnn.DynapcnnNetwork(discretize=True)`` itself: that
  module imports samna at import time and the PyPI samna is a stub that cannot be imported offline.
  tests/test_deploy_speck_sinabs.py (``test_integer_model_spikes_equal_discretized_sinabs_network``)
  shows, with only the samna module stood in for, that sinabs' discretized network and this integer
  model give the same spike counts, bit for bit; so these figures are sinabs' discretized network's.
- Per-core load: the chip layers' output events per second (spikes x 200 Hz) and synaptic
  operations per second are recorded per layer, for comparison with the chip's throughput limits.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

from deployment.speck.extract import extract
from deployment.speck.quantize import integer_model, parse_bias_ticks, recorded_bias_ticks, resolve_bias_ticks
from experiments.evaluate_heldout import held_out_sets
from spiking_attitude.analysis.activity import ActivityRecorder
from spiking_attitude.errors import InputError
from spiking_attitude.evaluate.report import constant_predictions, figures
from spiking_attitude.train.checkpoint import build_model, read_checkpoint
from spiking_attitude.train.data_setup import EvaluationData
from spiking_attitude.train.run_dir import write_text_atomic

RAD_TO_DEG = 180.0 / math.pi
STEPS_PER_S = 200.0


def run_file(model, evaluation: EvaluationData, path: Path, max_frames: int | None):
    """Predictions (T, 4) in degrees, and per chip neuron layer (spike sum, neurons, steps), synops."""
    sequence = evaluation.open(path)
    n = sequence.n_frames if max_frames is None else min(sequence.n_frames, max_frames)
    out, state = [], model.initial_state(1)
    with torch.no_grad(), ActivityRecorder(model) as activity:
        for frames, _aux in evaluation.input_chunks(sequence, n):
            estimate, state = model(frames, state)
            out.append(estimate[:, 0].float().numpy())
    neurons = {
        r.name: (float(r.spike_sum.sum()), r.spike_sum.numel(), r.steps * r.samples)
        for r in activity.neurons
        if r.name.startswith("chip.")
    }
    synops = {r.name: (r.synops, r.steps * r.samples) for r in activity.layers if r.name.startswith("chip.")}
    target = evaluation.labels(path, evaluation.primary_labels, n) * RAD_TO_DEG
    return np.concatenate(out) * RAD_TO_DEG, target, neurons, synops


def measure(
    record: dict, splits: dict[str, list[Path]], max_frames: int | None, bias_ticks: int | str = 1
) -> dict[str, Any]:
    model = build_model(record).eval()
    ticks = resolve_bias_ticks(extract(model), bias_ticks)
    candidates = {"float": model, "quantized": integer_model(model, ticks).eval()}
    mean_deg = np.asarray(record["data"]["label_mean"], dtype=np.float64) * RAD_TO_DEG
    result: dict[str, Any] = {
        "checkpoint": record["_path"],
        "model": record["model"],
        "bias_ticks": ticks,
        "splits": {},
    }
    for split, files in splits.items():
        evaluation = EvaluationData.from_checkpoint(record, files)
        block: dict[str, Any] = {"files": [str(f) for f in files]}
        layers: dict[str, dict[str, float]] = {}
        for name, candidate in candidates.items():
            predictions, targets, spikes, synops = [], [], {}, {}
            for path in files:
                p, t, n, s = run_file(candidate, evaluation, path, max_frames)
                predictions.append(p)
                targets.append(t)
                for layer, (total, count, steps) in n.items():
                    old = spikes.get(layer, (0.0, count, 0))
                    spikes[layer] = (old[0] + total, count, old[2] + steps)
                for layer, (ops, steps) in s.items():
                    old = synops.get(layer, (0.0, 0))
                    synops[layer] = (old[0] + ops, old[1] + steps)
            figs, _ = figures(predictions, targets, evaluation.frame_ms)
            reference, _ = figures(constant_predictions(targets, mean_deg), targets, evaluation.frame_ms)
            block[name] = {
                **{
                    k: figs[k]
                    for k in ("attitude_rmse_deg", "rate_rmse_dps", "attitude_masd_deg", "rate_masd_dps")
                },
                "attitude_ratio": figs["attitude_rmse_deg"] / reference["attitude_rmse_deg"],
                "rate_ratio": figs["rate_rmse_dps"] / reference["rate_rmse_dps"],
                "n_frames": int(sum(len(p) for p in predictions)),
            }
            for layer, (total, count, steps) in spikes.items():
                rate = total / max(count * steps, 1)
                entry = layers.setdefault(layer, {})
                entry[f"{name}_spikes_per_neuron_step"] = rate
                entry[f"{name}_events_per_s"] = total / max(steps, 1) * STEPS_PER_S
            for layer, (ops, steps) in synops.items():
                layers.setdefault(layer.removesuffix(".conv") + ".neuron", {})[f"{name}_synops_per_s"] = (
                    ops / max(steps, 1) * STEPS_PER_S
                )
        for entry in layers.values():
            a, b = entry.get("float_spikes_per_neuron_step"), entry.get("quantized_spikes_per_neuron_step")
            if a is not None and b is not None:
                entry["difference"] = b - a
                entry["relative_difference"] = (b - a) / a if a > 0 else None
        block["layers"] = layers
        worst = max(layers, key=lambda k: abs(layers[k].get("difference", 0.0))) if layers else None
        block["largest_firing_difference"] = None if worst is None else {"layer": worst, **layers[worst]}
        result["splits"][split] = block
    return result


def markdown(result: dict[str, Any]) -> str:
    lines = [
        f"# Quantization: `{result['model']['name']}` float vs chip integers",
        "",
        f"Checkpoint: {result['checkpoint']}",
        "",
        f"Bias ticks per 5 ms frame (the chip's leak clock at {200 * result['bias_ticks']} Hz): "
        f"{result['bias_ticks']}",
        "",
        "| split | frames | float att RMSE deg (ratio) | int8 att RMSE deg (ratio) "
        "| float rate RMSE deg/s (ratio) | int8 rate RMSE deg/s (ratio) | largest firing difference |",
        "|---|---|---|---|---|---|---|",
    ]
    for split, b in result["splits"].items():
        f, q, w = b["float"], b["quantized"], b["largest_firing_difference"] or {}
        diff = (
            f"{w['layer']}: {w['float_spikes_per_neuron_step']:.4f} -> "
            f"{w['quantized_spikes_per_neuron_step']:.4f}"
            if w
            else "-"
        )
        lines.append(
            f"| {split} | {f['n_frames']} | {f['attitude_rmse_deg']:.2f} ({f['attitude_ratio']:.2f}) | "
            f"{q['attitude_rmse_deg']:.2f} ({q['attitude_ratio']:.2f}) | "
            f"{f['rate_rmse_dps']:.1f} ({f['rate_ratio']:.2f}) | "
            f"{q['rate_rmse_dps']:.1f} ({q['rate_ratio']:.2f}) | {diff} |"
        )
    lines += [
        "",
        "Per chip layer (spikes per neuron and 5 ms step; events and synops per second at 200 Hz):",
        "",
    ]
    for split, b in result["splits"].items():
        lines.append(f"- {split}:")
        for layer, e in b["layers"].items():
            lines.append(
                f"  - `{layer}`: float {e.get('float_spikes_per_neuron_step', 0):.4f}, int8 "
                f"{e.get('quantized_spikes_per_neuron_step', 0):.4f}; int8 "
                f"{e.get('quantized_events_per_s', 0):,.0f} events/s out, "
                f"{e.get('quantized_synops_per_s', 0):,.0f} synops/s in"
            )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", help="checkpoint file or shipped name (speck, speck_hybrid, ...)")
    parser.add_argument("--data", type=Path, required=True, help="held-out dataset folder with splits.yaml")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--max-frames", type=int, default=None, help="frames per flight (default: all)")
    parser.add_argument("--splits", nargs="+", default=None, help="only these splits")
    parser.add_argument(
        "--bias-ticks",
        default=None,
        help="ticks of the chip's leak clock per 5 ms frame (a positive integer, or auto: "
        "deployment.speck.quantize.bias_ticks_for); default: the checkpoint's recorded "
        "choice (deployment.speck.bias_ticks), else 1 (sinabs' discretize), as export speck",
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    try:
        record = read_checkpoint(args.checkpoint)
        listed = held_out_sets(args.data)
        splits = {name: files for name, files in listed.items() if args.splits is None or name in args.splits}
        if not splits:
            raise InputError(
                args.data / "splits.yaml", None, "at least one split of files", repr(list(listed))
            )
        ticks = recorded_bias_ticks(record) if args.bias_ticks is None else parse_bias_ticks(args.bias_ticks)
        result = measure(record, splits, args.max_frames, ticks)
    except InputError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(args.out / "quantization.json", json.dumps(result, indent=2, default=float))
    write_text_atomic(args.out / "quantization.md", markdown(result))
    print(markdown(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
