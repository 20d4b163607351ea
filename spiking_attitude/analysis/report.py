"""``analyze(model, chunks)``: firing rates, sparsity, synaptic operations and energy of one run.

A run's report is plain data; :func:`combine` joins the runs of several checkpoints into the file the
command line writes (``analysis.json``). Blocks of a run:

``input``
    the event frames: events per frame, share of non-zero pixels (input sparsity).
``firing``
    per neuron layer: spikes per neuron per step, in Hz at 200 Hz, share of silent neurons, share
    of neurons firing more than once per step on average (multi-spike), quantiles of the
    per-neuron rates (the full per-neuron distributions are in the plots), and for IF neurons with a
    lower bound (Speck's ``min_v``) the mean share of membranes held there (``at_min_v_share``:
    neurons that only a large input wakes, and whose surrogate gradient is about zero).
``activation_sparsity``
    per layer fed by graded values (ELU outputs, GRU states, normalised frames): the share of
    non-zero and of near-zero (``|x| < 0.01``) inputs.
``synops``
    per synaptic layer: what feeds it, dense MACs, synaptic operations (layers fed by counts) and
    sparse MACs; totals per estimate; the dense MACs of the ConvGRU baseline (``vision`` at the same
    resolution) and the ratio.
``energy``
    the analysed model's row (measured activity) and the rows of the non-spiking variants at the same
    resolution (architecture only: their dense cost does not depend on the data); every column is
    labelled as an estimate or a measurement (``energy.py``).
``source``
    every per-operation figure, its unit, source and kind (published, derived, assumption).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

from spiking_attitude.analysis.activity import Activity, ActivityRecorder, NeuronRecord
from spiking_attitude.analysis.energy import COLUMN_NOTES, STEP_S, OperationCounts, energy_row, sources

DENSE_VARIANTS = ("vision", "vision_motor", "vision_gyro", "vision_ff")
BASELINE = "vision"
SYNOPS_DEFINITION = (
    "synops = sum over inputs of event/spike count x fan-out, exact per layer (kernel, stride, padding, "
    "output channels); dense MACs = C_out*H_out*W_out*C_in*k*k per convolution, in*out per linear layer; "
    "element-wise operations are not counted"
)

Chunks = Iterable[tuple[Tensor, Tensor | None]]


@dataclass(frozen=True)
class Analysis:
    """One run: the report (plain data, JSON-ready) and the per-neuron firing rates (for the plots)."""

    report: dict[str, Any]
    neuron_rates: dict[str, np.ndarray]


class InputStatistics:
    """Events per frame and share of pixels with an event, accumulated over chunks of frames."""

    def __init__(self) -> None:
        self.frames = 0
        self.events = 0.0
        self.events_max = 0.0
        self.active_pixels = 0.0
        self.pixels = 0
        self.max_count = 0.0

    def add(self, frames: Tensor) -> None:
        """``frames`` (t, B, 2, H, W) raw counts."""
        per_frame = frames.flatten(2).sum(-1)  # (t, B)
        active = frames.abs().sum(2) > 0  # (t, B, H, W)
        self.frames += frames.shape[0]
        self.events += float(per_frame.mean(1).sum())
        self.events_max = max(self.events_max, float(per_frame.max()))
        self.active_pixels += float(active.sum())
        self.pixels += active.numel()
        self.max_count = max(self.max_count, float(frames.max()))

    def summary(self) -> dict[str, Any]:
        return {
            "n_frames": self.frames,
            "events_per_frame_mean": self.events / max(self.frames, 1),
            "events_per_frame_max": self.events_max,
            "pixel_nonzero_share_mean": self.active_pixels / max(self.pixels, 1),
            "max_count_per_pixel": self.max_count,
        }


def run_recorded(
    model: nn.Module, chunks: Chunks, statistics: bool = True
) -> tuple[Activity, InputStatistics]:
    """Run ``model`` over ``chunks`` of (frames (t, B, 2, H, W), aux) from its initial state."""
    inputs = InputStatistics()
    state = None
    with torch.no_grad(), ActivityRecorder(model, statistics) as activity:
        for frames, aux in chunks:
            if state is None:
                state = model.initial_state(frames.shape[1])
            _, state = model(frames, state, aux=aux)
            if statistics:
                inputs.add(frames)
    return activity, inputs


def operation_counts(layers: Iterable[Any]) -> OperationCounts:
    """Per-estimate totals of the layer records ``layers`` (an :class:`Activity`'s ``layers``, or a
    part of them): dense MACs, synops of count-fed layers, dense MACs of graded-fed layers."""
    dense = event = graded = 0.0
    for record in layers:
        summary = record.summary()
        dense += summary["dense_macs_per_step"]
        if record.counts_only:
            event += summary["synops_per_step"]
        else:
            graded += summary["dense_macs_per_step"]
    return OperationCounts(dense, event, graded)


def _runs_on_host(layer: str, host_modules: tuple[str, ...]) -> bool:
    return any(layer == name or layer.startswith(f"{name}.") for name in host_modules)


def energy_split(activity: Activity, host_modules: tuple[str, ...]) -> dict[str, Any]:
    """Energy per estimate of the chip part and of the host part of a split model, apart.

    The chip part (layers outside ``host_modules``) is costed as Speck (resting power over 5 ms plus
    its synaptic operations at the assumed per-synop bracket); the host part as 45 nm arithmetic:
    dense (what a GPU or CPU executes) and event-driven (synops where its input is spikes). The two
    are estimates of different kinds and add up only as an order of magnitude.
    """
    parts: dict[str, list] = {"chip": [], "host": []}
    for record in activity.layers:
        parts["host" if _runs_on_host(record.name, host_modules) else "chip"].append(record)
    chip, host = operation_counts(parts["chip"]), operation_counts(parts["host"])
    chip_row = energy_row("chip", chip, chip_mappable=True).as_dict()
    host_row = energy_row("host", host, chip_mappable=False).as_dict()
    return {
        "unit": "microjoule per estimate (one 5 ms step)",
        "host_modules": list(host_modules),
        "chip": {
            "layers": [r.name for r in parts["chip"]],
            "synops_per_estimate": chip.event_synops,
            "dense_macs_per_estimate": chip.dense_macs,
            "speck_low_uJ": chip_row["speck_low_uJ"],
            "speck_high_uJ": chip_row["speck_high_uJ"],
        },
        "host": {
            "layers": [r.name for r in parts["host"]],
            "synops_per_estimate": host.event_synops,
            "dense_macs_per_estimate": host.dense_macs,
            "dense_45nm_uJ": host_row["dense_45nm_uJ"],
            "event_45nm_uJ": host_row["event_45nm_uJ"],
        },
        "note": "chip: speck_resting_power x 5 ms + synops x speck_synop_low/high (assumed); host: "
        "arithmetic-only 45 nm estimates (no memory, no static power); see source",
    }


def dense_macs(model: nn.Module) -> float:
    """Dense MACs of one step (independent of the data): one step on a frame of zeros."""
    frame = torch.zeros(1, 1, *tuple(model.input_shape))
    aux = torch.zeros(1, 1, model.aux_size) if getattr(model, "aux_size", 0) else None
    activity, _ = run_recorded(model, [(frame, aux)], statistics=False)
    return float(sum(record.dense_macs for record in activity.layers))


def _firing(record: NeuronRecord) -> dict[str, Any]:
    rates = record.rates().numpy()
    quantiles = np.quantile(rates, [0.05, 0.25, 0.5, 0.75, 0.95]) if rates.size else np.zeros(5)
    mean = float(rates.mean()) if rates.size else 0.0
    return {
        "layer": record.name,
        "kind": record.kind,
        "neurons": int(rates.size),
        "spikes_per_neuron_per_step": mean,
        "firing_rate_hz": mean / STEP_S,
        "silent_share": float((rates == 0).mean()) if rates.size else 0.0,
        "multi_spike_share": float((rates > 1).mean()) if rates.size else 0.0,
        "max_spikes_per_neuron_step": record.max_count,
        "at_min_v_share": record.at_min_v_share(),
        "per_neuron_quantiles": dict(zip(("p05", "p25", "p50", "p75", "p95"), map(float, quantiles))),
    }


def _geometry(model: nn.Module) -> dict[str, Any]:
    options = dict(model.spec.options) if hasattr(model, "spec") else {}
    return {key: options[key] for key in ("resolution", "crop") if key in options}


def architecture_rows(geometry: dict[str, Any], skip: str | None = None) -> list[dict[str, Any]]:
    """Energy rows of the non-spiking variants from their dense MACs (no weights or data needed)."""
    from spiking_attitude import models

    rows = []
    for name in DENSE_VARIANTS:
        if name == skip:
            continue
        macs = dense_macs(models.build(name, **geometry))
        note = "architecture only (dense, data-independent)"
        if name == BASELINE:
            note += "; measured system figure: the paper's Jetson Orin NX running the pipeline"
        row = energy_row(
            name, OperationCounts(macs, 0.0, macs), chip_mappable=False, measured_system=name == BASELINE
        )
        rows.append({**row.as_dict(), "note": note})
    return rows


def analyze(
    model: nn.Module,
    chunks: Chunks | Tensor,
    chip_mappable: bool | None = None,
    variant: str | None = None,
    with_architecture_rows: bool = True,
    label: str | None = None,
) -> Analysis:
    """The analysis of ``model`` over ``chunks`` (or one tensor of frames (T, B, 2, H, W)).

    ``chip_mappable`` says whether Speck can run the model (the command line asks
    ``deployment.speck``; ``None`` = unknown: no Speck column). ``label`` names the run (default: the
    variant), e.g. the checkpoint when two runs share a variant.
    """
    from spiking_attitude import models

    if isinstance(chunks, Tensor):
        chunks = [(chunks, None)]
    variant = variant or getattr(getattr(model, "spec", None), "name", type(model).__name__)
    activity, inputs = run_recorded(model, chunks)
    if inputs.frames == 0:
        raise ValueError("analyze needs at least one frame")
    counts = operation_counts(activity.layers)
    host_modules = getattr(model, "host_modules", ())
    layers = [record.summary() for record in activity.layers]
    geometry = _geometry(model)
    baseline = dense_macs(models.build(BASELINE, **geometry))
    note = "measured activity on the analysed sequence"
    if not activity.neurons:
        note += "; no spiking layer: the event column equals the dense one"
    own = energy_row(
        variant, counts, chip_mappable=chip_mappable, measured_system=variant == BASELINE
    ).as_dict()
    rows = [{**own, "note": note}]
    if with_architecture_rows:
        rows += architecture_rows(geometry, skip=variant)
    report = {
        "label": label or variant,
        "variant": variant,
        "model": model.spec.to_dict() if hasattr(model, "spec") else None,
        "chip_mappable": chip_mappable,
        "input": inputs.summary(),
        "firing": {
            "unit": "spikes per neuron per 5 ms step; firing_rate_hz = that / 5 ms",
            "per_layer": [_firing(record) for record in activity.neurons],
        },
        "activation_sparsity": [
            {k: layer[k] for k in ("layer", "input_nonzero_share", "input_near_zero_share")}
            for layer in layers
            if layer["input"] == "graded"
        ],
        "synops": {
            "definition": SYNOPS_DEFINITION,
            "per_estimate": counts.event_synops,
            "dense_macs_per_estimate": counts.dense_macs,
            "graded_dense_macs_per_estimate": counts.graded_dense_macs,
            "baseline": {"variant": BASELINE, "geometry": geometry, "dense_macs_per_estimate": baseline},
            "synops_over_baseline_macs": counts.event_synops / baseline if baseline else None,
            "per_layer": layers,
        },
        "energy": {"unit": "microjoule per estimate (one 5 ms step)", "columns": COLUMN_NOTES, "rows": rows},
        "energy_split": energy_split(activity, tuple(host_modules))
        if host_modules and chip_mappable
        else None,
        "source": sources(),
    }
    rates = {record.name: record.rates().numpy() for record in activity.neurons}
    return Analysis(report, rates)


def combine(analyses: list[Analysis], provenance: dict[str, Any] | None = None) -> dict[str, Any]:
    """One document for several runs: each run, and one energy table (measured rows first)."""
    measured = [{**a.report["energy"]["rows"][0], "variant": a.report["label"]} for a in analyses]
    seen = {a.report["variant"] for a in analyses}
    architecture = []
    for analysis in analyses:
        for row in analysis.report["energy"]["rows"][1:]:
            if row["variant"] not in seen:
                seen.add(row["variant"])
                architecture.append(row)
    return {
        "runs": [a.report for a in analyses],
        "firing": {a.report["label"]: a.report["firing"]["per_layer"] for a in analyses},
        "synops": {
            a.report["label"]: {
                k: a.report["synops"][k]
                for k in ("per_estimate", "dense_macs_per_estimate", "synops_over_baseline_macs")
            }
            for a in analyses
        },
        "energy": {
            "unit": "microjoule per estimate (one 5 ms step)",
            "columns": COLUMN_NOTES,
            "rows": measured + architecture,
        },
        "source": sources(),
        "provenance": provenance,
    }
