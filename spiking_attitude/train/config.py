"""The training config: YAML -> typed, validated dataclasses, before any work starts.

A config file has five sections (every field has a default except ``model.name`` and the data)::

    model:      name, options, init                 -> spiking_attitude.models.build(name, **options)
    data:       manifest or train/val file lists, and the fields of spiking_attitude.data.DataConfig
    optim:      lr, batch_size, epochs / max_steps, loss weights, gradient clipping
    validation: enabled, every_steps, max_frames
    run:        seed, device, amp, num_workers, logging, checkpoint and validation cadence

Design choices:
- Defaults are the paper's recipe: Adam with learning rate 1e-4, MSE with weight 10 on the attitude
  terms and 1 on the rates, truncated BPTT on windows of 10 frames inside random slices of 100 frames
  (``data``), the flip and polarity augmentations (``data``).
- Validation happens in :func:`load_config` and :func:`check_files`, both before a model is built or
  a file is opened for training, so a typo costs a second, not an epoch. Unknown fields are errors
  (a misspelt ``learning_rate`` must not silently train with the default).
- Relative paths in a config are relative to the config file's folder, so a config means the same
  from any working directory; the run directory records the resolved absolute paths.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import yaml

from spiking_attitude.errors import InputError
from spiking_attitude.train.schema import from_mapping, schema_defaults, to_plain


@dataclass(frozen=True)
class ModelSection:
    """Which estimator: a registered name, the builder's keyword options, and optional initial weights.

    ``init`` names a checkpoint file or a shipped pretrained estimator whose weights start the run
    (fine-tuning, e.g. a shipped ``vision`` adapted to a new scene). It must record the same variant
    and options; only the weights are taken (a fresh optimiser, step 0), and a resumed run ignores it
    because ``last.pt`` already holds the weights.
    """

    name: str
    options: dict[str, Any] = field(default_factory=dict)
    init: str | None = None


@dataclass(frozen=True)
class OptimSection:
    """Optimisation: Adam, the weighted MSE loss, and when to stop (``epochs`` and/or ``max_steps``)."""

    lr: float = 1e-4
    batch_size: int = 8
    epochs: int | None = None
    max_steps: int | None = None
    attitude_weight: float = 10.0
    rate_weight: float = 1.0
    weight_decay: float = 0.0
    grad_clip_norm: float | None = None
    schedule: Literal["constant", "cosine", "linear"] = "constant"  # train/schedule.py
    warmup_steps: int = 0
    final_lr_fraction: float = 0.0  # the learning rate at the last step, as a fraction of lr


@dataclass(frozen=True)
class ValidationSection:
    """Validation on the held-out sequences: whole sequences from a reset state, as in evaluation."""

    enabled: bool = True
    every_steps: int | None = None  # also validate every N steps (always at the end of an epoch)
    max_frames: int | None = None  # only the first N frames of each sequence (cheaper, for CPU runs)
    # "train": under the training's mixed precision (run.amp); "float32": always in float32, as
    # evaluation runs, so that the checkpoint selected is judged as it will be used
    precision: Literal["train", "float32"] = "train"


@dataclass(frozen=True)
class RunSection:
    """Execution: seeds, device, precision, workers, logging and checkpoint cadence."""

    seed: int = 0
    device: str = "auto"  # auto (CUDA when present), cpu, cuda, cuda:N
    # mixed precision through torch.autocast: true, false, or "auto" (bfloat16 where the hardware
    # has it natively: AMX / AVX512-BF16 on a CPU; train/precision.py)
    amp: bool | Literal["auto"] = False
    amp_dtype: Literal["bfloat16", "float16"] = "bfloat16"
    num_workers: int = 0
    threads: int | None = None  # torch CPU threads while training (None: torch's default)
    channels_last: bool = False  # weights in channels-last memory format (faster convolutions on CPU)
    log_every: int = 10  # steps per row of metrics.csv
    checkpoint_every: int = 500  # steps between writes of last.pt
    progress: bool = True  # tqdm progress bar
    tensorboard: bool = False  # also log to RUN/tensorboard (needs the tensorboard package)


@dataclass(frozen=True)
class TrainConfig:
    """A whole training config; ``source`` is the file it came from (for error messages)."""

    model: ModelSection
    data: dict[str, Any]
    optim: OptimSection = field(default_factory=OptimSection)
    validation: ValidationSection = field(default_factory=ValidationSection)
    run: RunSection = field(default_factory=RunSection)
    source: str | None = None

    def to_plain(self) -> dict[str, Any]:
        """The config as plain data (for config.yaml and checkpoints), without ``source``."""
        plain = to_plain(self)
        plain.pop("source", None)
        return plain


def config_defaults() -> dict[str, Any]:
    """Dotted field path -> default of every config field that has one (the ``data`` fields included)."""
    from spiking_attitude.data import DataConfig

    defaults = schema_defaults(TrainConfig)
    defaults.pop("source", None)
    return {**defaults, **schema_defaults(DataConfig, "data")}


def _check(condition: bool, source: str | None, field_name: str, expected: str, found: Any) -> None:
    if not condition:
        raise InputError(source, field_name, expected, repr(found))


def validate_values(config: TrainConfig) -> TrainConfig:
    """Range checks that types alone cannot express; also the model name against the registry."""
    src = config.source
    o, r, v = config.optim, config.run, config.validation
    _check(o.lr > 0, src, "optim.lr", "a positive number", o.lr)
    _check(o.batch_size >= 1, src, "optim.batch_size", "a positive integer", o.batch_size)
    _check(
        o.epochs is not None or o.max_steps is not None,
        src,
        "optim.epochs",
        "optim.epochs or optim.max_steps (when to stop)",
        None,
    )
    _check(o.epochs is None or o.epochs >= 1, src, "optim.epochs", "a positive integer", o.epochs)
    _check(o.max_steps is None or o.max_steps >= 1, src, "optim.max_steps", "a positive integer", o.max_steps)
    _check(o.attitude_weight >= 0, src, "optim.attitude_weight", "a number >= 0", o.attitude_weight)
    _check(o.rate_weight >= 0, src, "optim.rate_weight", "a number >= 0", o.rate_weight)
    _check(
        o.attitude_weight + o.rate_weight > 0, src, "optim.rate_weight", "a loss weight > 0", o.rate_weight
    )
    _check(o.weight_decay >= 0, src, "optim.weight_decay", "a number >= 0", o.weight_decay)
    _check(
        o.grad_clip_norm is None or o.grad_clip_norm > 0,
        src,
        "optim.grad_clip_norm",
        "null or a positive number",
        o.grad_clip_norm,
    )
    _check(o.warmup_steps >= 0, src, "optim.warmup_steps", "an integer >= 0", o.warmup_steps)
    _check(
        0.0 <= o.final_lr_fraction <= 1.0,
        src,
        "optim.final_lr_fraction",
        "a fraction in [0, 1]",
        o.final_lr_fraction,
    )
    _check(
        v.every_steps is None or v.every_steps >= 1,
        src,
        "validation.every_steps",
        "null or a positive integer",
        v.every_steps,
    )
    _check(
        v.max_frames is None or v.max_frames >= 2,
        src,
        "validation.max_frames",
        "null or an integer >= 2",
        v.max_frames,
    )
    _check(
        r.device == "auto" or r.device == "cpu" or r.device.split(":")[0] == "cuda",
        src,
        "run.device",
        "auto, cpu, cuda or cuda:N",
        r.device,
    )
    _check(r.num_workers >= 0, src, "run.num_workers", "an integer >= 0", r.num_workers)
    _check(r.threads is None or r.threads >= 1, src, "run.threads", "null or a positive integer", r.threads)
    _check(r.log_every >= 1, src, "run.log_every", "a positive integer", r.log_every)
    _check(r.checkpoint_every >= 1, src, "run.checkpoint_every", "a positive integer", r.checkpoint_every)
    if r.tensorboard:
        try:
            import torch.utils.tensorboard  # noqa: F401
        except ImportError:
            raise InputError(
                src, "run.tensorboard", "the tensorboard package (pip install tensorboard) or false"
            ) from None
    _validate_model(config)
    _validate_init(config)
    return config


def _validate_model(config: TrainConfig) -> None:
    from spiking_attitude import models

    name = config.model.name
    if name not in models.available():
        raise InputError(config.source, "model.name", f"one of {', '.join(models.available())}", repr(name))
    accepted = models.default_options(name)
    for key in config.model.options:
        if key not in accepted:
            raise InputError(
                config.source, f"model.options.{key}", f"an option of '{name}': {', '.join(sorted(accepted))}"
            )


def _validate_init(config: TrainConfig) -> None:
    """``model.init`` must be a readable checkpoint of the config's variant and options."""
    init = config.model.init
    if init is None:
        return
    from spiking_attitude import models
    from spiking_attitude.train.checkpoint import read_checkpoint

    try:
        record = read_checkpoint(init)
    except InputError as err:
        raise InputError(
            config.source, "model.init", "a checkpoint file or a pretrained estimator name", str(err)
        ) from None
    wanted = models.build(config.model.name, **config.model.options).spec.to_dict()
    if not models.same_model(record["model"], wanted):
        raise InputError(
            config.source, "model.init", f"a checkpoint of the config's model {wanted}", repr(record["model"])
        )


def parse_config(data: Any, source: str | os.PathLike[str] | None = None) -> TrainConfig:
    """A validated :class:`TrainConfig` from already-parsed YAML data."""
    src = None if source is None else str(source)
    if not isinstance(data, dict):
        raise InputError(src, None, "a YAML mapping with sections model, data, optim, validation, run")
    if "source" in data:
        raise InputError(src, "source", "one of the sections model, data, optim, validation, run")
    config = from_mapping(TrainConfig, data, src)
    config = replace(config, source=src)
    from spiking_attitude.train.data_setup import validate_data_section

    config = replace(config, data=validate_data_section(config.data, config))
    config = _resolve_init(config)
    return validate_values(config)


def _resolve_init(config: TrainConfig) -> TrainConfig:
    """``model.init`` as an absolute path when it is a path (relative to the config's folder)."""
    init = config.model.init
    if init is None:
        return config
    from spiking_attitude.train.checkpoint import is_pretrained_name

    if is_pretrained_name(init):
        return config
    base = Path(config.source).resolve().parent if config.source else Path.cwd()
    path = Path(init).expanduser()
    resolved = str(path if path.is_absolute() else (base / path).resolve())
    return replace(config, model=replace(config.model, init=resolved))


def load_config(path: str | os.PathLike[str], check_data_files: bool = True) -> TrainConfig:
    """Read and validate a training config file (and the configs it ``extends``, see
    :mod:`~spiking_attitude.train.config_tree`); with ``check_data_files`` the data must exist too."""
    from spiking_attitude.train.config_tree import field_origin, read_config_tree

    path = Path(path)
    data, origins = read_config_tree(path)
    try:
        config = parse_config(data, path)
        if check_data_files:
            from spiking_attitude.train.data_setup import check_files

            check_files(config)
    except InputError as err:  # name the file that set the field, which may be a base
        origin = field_origin(origins, err.field)
        if origin is None or origin == path or err.source != str(path):
            raise
        raise InputError(origin, err.field, err.expected, err.found) from None
    return config


def dump_config(config: TrainConfig) -> str:
    """The config as YAML text (what RUN/config.yaml holds)."""
    return yaml.safe_dump(config.to_plain(), sort_keys=False)
