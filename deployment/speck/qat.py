"""Quantization-aware fine-tuning of a trained checkpoint, and metrics before and after quantization.

``finetune_quantized(checkpoint, config, out, steps)`` loads the checkpoint, turns on fake
quantization (``quantize.enable_fake_quantization``: weights, biases and thresholds rounded to the
chip's integers in the forward pass, straight-through gradients), and runs the repository's own
training loop (``spiking_attitude.train``: the paper's truncated BPTT, loss and Adam) for ``steps``
steps on the data of a training config. The rounded values are then baked into the weights and
written as an ordinary checkpoint, ``out/speck_qat.pt``, whose float weights are exactly
representable on the chip.

``quantization_metrics(models, checkpoint_record, data)`` runs models over a sequence from a reset
and scores them with the evaluation's metric functions (RMSE, MASD, delay), so the effect of
quantization is measured the way the paper measures estimators.

Design choice: the fine-tuning uses the training loop's ``Trainer`` with a model built here (the
checkpoint's weights, fake-quantized) instead of a copy of the loop, so QAT runs with exactly the
recipe, logging and checkpointing of ordinary training; its run directory is ``out/qat_run``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from deployment.speck.quantize import disable_fake_quantization, enable_fake_quantization, integer_model

RAD_TO_DEG = 180.0 / np.pi


def finetune_quantized(
    checkpoint: str | os.PathLike[str],
    config_path: str | os.PathLike[str],
    out: str | os.PathLike[str],
    steps: int,
    lr: float | None = None,
) -> tuple[nn.Module, Path]:
    """Fine-tune ``checkpoint`` with fake quantization for ``steps`` steps; (model, checkpoint path)."""
    from spiking_attitude.errors import InputError
    from spiking_attitude.provenance import provenance
    from spiking_attitude.train.checkpoint import build_model, read_checkpoint, save_checkpoint
    from spiking_attitude.train.config import load_config, parse_config
    from spiking_attitude.train.config_tree import read_config_tree
    from spiking_attitude.train.data_setup import build_training_data, check_files
    from spiking_attitude.train.distributed import DistInfo
    from spiking_attitude.train.loop import Trainer, resolve_device
    from spiking_attitude.train.rng import seed_everything
    from spiking_attitude.train.run_dir import prepare_run_dir
    from spiking_attitude.train.schema import to_plain

    if steps < 1:
        raise InputError(None, "--qat-steps", "a positive number of steps", str(steps))
    record = read_checkpoint(checkpoint)
    load_config(config_path, check_data_files=False)  # the file as written: one-line errors naming it
    raw, _ = read_config_tree(Path(config_path))  # the configs it extends merged in
    if raw["model"].get("name") != record["model"]["name"]:
        raise InputError(
            config_path,
            "model.name",
            f"the checkpoint's model {record['model']['name']!r}",
            raw["model"]["name"],
        )
    # The checkpoint decides the architecture (and so the frames the data section must make).
    raw["model"]["options"] = to_plain(dict(record["model"].get("options") or {}))
    raw.setdefault("optim", {})
    raw["optim"].pop("epochs", None)
    raw["optim"]["max_steps"] = steps
    if lr is not None:
        raw["optim"]["lr"] = lr
    config = parse_config(raw, config_path)
    check_files(config)
    out = Path(out)
    run_dir = out / "qat_run"
    prepare_run_dir(run_dir, config.to_plain(), False, config.source)
    info = DistInfo()
    device = resolve_device(config.run.device, info)
    seed_everything(config.run.seed)
    model = build_model(record).to(device)
    enable_fake_quantization(model)
    data = build_training_data(config, info, expected_frame_shape=tuple(model.input_shape))
    result = Trainer(config, run_dir, model, data, info, device, provenance()).run()
    model = model.cpu()
    disable_fake_quantization(model)
    path = save_checkpoint(
        out / "speck_qat.pt",
        model,
        config=record.get("config"),
        data=record.get("data"),
        provenance=provenance(),
        metrics={"qat": {"steps": steps, "status": result.status, "from": str(record["_path"])}},
    )
    return model.eval(), path


def quantization_metrics(
    candidates: dict[str, nn.Module],
    record: dict[str, Any],
    data: str | os.PathLike[str],
    max_frames: int | None = None,
) -> dict[str, Any]:
    """The evaluation's figures (RMSE, MASD, delay vs the file's labels) of each candidate model."""
    from spiking_attitude.evaluate.report import figures
    from spiking_attitude.evaluate.run import predict_sequence
    from spiking_attitude.train.data_setup import EvaluationData

    path = Path(data)
    evaluation = EvaluationData.from_checkpoint(record, [path])
    sequence = evaluation.open(path)
    n = sequence.n_frames if max_frames is None else min(sequence.n_frames, max_frames)
    target = evaluation.labels(path, evaluation.primary_labels, n) * RAD_TO_DEG
    results: dict[str, Any] = {"labels": evaluation.primary_labels, "n_frames": n, "file": str(path)}
    for name, model in candidates.items():
        chunks = evaluation.input_chunks(sequence, n)
        prediction = predict_sequence(model, chunks, torch.device("cpu")) * RAD_TO_DEG
        block, _ = figures([prediction], [target], evaluation.frame_ms)
        results[name] = block
    return results


def before_after(
    model: nn.Module, qat_model: nn.Module | None = None, bias_ticks: int | str = 1
) -> dict[str, nn.Module]:
    """The candidates compared: float, chip integers, and (after QAT) the fine-tuned chip integers."""
    candidates = {"float": model, "quantized": integer_model(model, bias_ticks)}
    if qat_model is not None:
        candidates["qat_float"] = qat_model
        candidates["qat_quantized"] = integer_model(qat_model, bias_ticks)
    return candidates
