"""The training loop: the paper's truncated BPTT over random slices, exactly resumable.

One optimiser step per *window* (10 frames) of a batch of slices (100 frames): the recurrent state
is reset at the first window of a slice and carried, detached, into the next window of the same
slice, so gradients flow through at most 10 frames while the memory sees the whole slice.

Design choices:
- Everything that decides the next step lives in the checkpoint: weights, Adam moments, gradient
  scaler, RNG states, the sampler position (epoch, batch index inside the epoch; the sampler is a
  pure function of (seed, epoch)) and the carried recurrent state. Resuming therefore reproduces an
  uninterrupted run bit for bit (tested), whether it stopped at a signal, a crash after a periodic
  checkpoint, or the end of a shorter ``max_steps``.
- SIGINT / SIGTERM only set a flag; the loop finishes the current step, writes last.pt and returns,
  so a checkpoint is never written from inside a signal handler mid-update. A second SIGINT
  interrupts at once (default behaviour restored after the first).
- A non-finite loss is detected before ``backward``: the weights are still those of the last good
  step; training stops with a message naming the step, and no checkpoint is overwritten.
- Validation runs whole held-out sequences from a reset state without resets inside (as evaluation
  does), optionally capped to the first ``validation.max_frames`` frames; best.pt keeps the lowest
  validation loss. A run from ``model.init`` validates at step 0 too: a fine-tune that only makes the
  starting weights worse on validation then keeps them as best.pt (the demo's fine-tune did so).
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import torch

from spiking_attitude.errors import InputError
from spiking_attitude.models.outputs import set_output_statistics
from spiking_attitude.train.checkpoint import model_record, origin, read_checkpoint, save_checkpoint
from spiking_attitude.train.config import TrainConfig, config_defaults
from spiking_attitude.train.config_tree import relative_paths
from spiking_attitude.train.distributed import (
    DistInfo,
    any_rank,
    gather_objects,
    resolve_device,
    setup_distributed,
    sum_over_ranks,
    teardown_distributed,
)
from spiking_attitude.train.loss import weighted_mse
from spiking_attitude.train.precision import describe as describe_precision
from spiking_attitude.train.precision import resolve_amp
from spiking_attitude.train.rng import capture_rng, restore_rng, seed_everything
from spiking_attitude.train.run_dir import CsvLog, data_fingerprints, prepare_run_dir, write_provenance
from spiking_attitude.train.schedule import learning_rate

RAD_TO_DEG = 180.0 / math.pi


class TrainingDiverged(Exception):
    """The loss became NaN or infinite; the last good checkpoint is kept."""

    def __init__(self, step: int, value: float | str, checkpoint: Path | None) -> None:
        self.step, self.value, self.checkpoint = step, value, checkpoint
        kept = f"last good checkpoint kept: {checkpoint}" if checkpoint else "no checkpoint was written"
        if isinstance(value, str):
            what = f"{value} after step {step}"
        else:
            what = f"loss is {value} at step {step} (its update not applied)"
        super().__init__(f"{what}; {kept}")


@dataclass
class Progress:
    """Where training stands; saved in every checkpoint."""

    epoch: int = 0
    batch_in_epoch: int = 0  # index of the next batch of this epoch
    step: int = 0  # optimiser steps done
    frames_seen: int = 0  # frames trained on (all ranks)
    best_val_loss: float = math.inf
    best_step: int = -1
    last_val_step: int = -1
    carry_state: list[list[torch.Tensor]] | None = None  # per rank: recurrent state entering the next batch
    train_seconds: float = 0.0
    train_cpu_seconds: float = 0.0  # CPU time of the training steps (this process, all its threads)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Progress:
        return cls(**{k: v for k, v in data.items() if k in cls.__dataclass_fields__})


@dataclass
class TrainResult:
    status: str  # "finished" or "interrupted"
    run_dir: Path
    progress: Progress
    last: Path
    best: Path | None
    signal_name: str | None = None
    validation: list[dict[str, float]] = field(default_factory=list)
    is_main: bool = True  # rank 0 (or a single process): the one that reports


class StopRequest:
    """Turns SIGINT / SIGTERM into a flag for the duration of a ``with`` block (main thread only)."""

    def __init__(self) -> None:
        self.signal_name: str | None = None
        self._previous: dict[int, Any] = {}

    @property
    def requested(self) -> bool:
        return self.signal_name is not None

    def _handler(self, signum, frame) -> None:
        self.signal_name = signal.Signals(signum).name
        if signum == signal.SIGINT:  # a second Ctrl-C interrupts immediately
            signal.signal(signal.SIGINT, self._previous.get(signal.SIGINT, signal.default_int_handler))

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


def detach_state(state: tuple) -> tuple:
    return type(state)(*(s.detach() for s in state))


def autocast_dtype(config: TrainConfig, device: torch.device) -> torch.dtype | None:
    """The autocast dtype of ``run.amp`` on ``device`` (None: float32), resolved once per run."""
    if not resolve_amp(config.run.amp, config.run.amp_dtype, device):
        return None
    return torch.bfloat16 if config.run.amp_dtype == "bfloat16" else torch.float16


@contextmanager
def _autocast(dtype: torch.dtype | None, device: torch.device):
    if dtype is None:
        yield
    else:
        with torch.autocast(device_type=device.type, dtype=dtype):
            yield


@torch.no_grad()
def validate(
    model,
    data,
    config: TrainConfig,
    device: torch.device,
    info: DistInfo,
    label_mean: list[float] | None = None,
) -> dict[str, float]:
    """Weighted MSE and RMSE (deg, deg/s) over whole validation sequences, state reset once per file.

    With ``label_mean`` (the mean training label) the figures also hold the mean-label predictor's
    RMSE on the same frames and the ratios ``attitude_ratio`` / ``rate_ratio`` (1: no better than
    always answering the mean), and the MASD of the estimates (``attitude_masd_deg``,
    ``rate_masd_dps``: near zero means a collapsed, constant output).
    """
    model.eval()
    dtype = autocast_dtype(config, device) if config.validation.precision == "train" else None
    # loss*n, att_se, rate_se, n_frames, n_att_values, ref att_se, ref rate_se, att_asd, rate_asd, n_diffs
    sums = torch.zeros(10, dtype=torch.float64)
    w_att, w_rate = config.optim.attitude_weight, config.optim.rate_weight
    mean = None if label_mean is None else torch.tensor(label_mean, dtype=torch.float32, device=device)
    for sequence in data.val_sequences[info.rank :: info.world_size]:
        state = model.initial_state(1, device=device)
        previous = None  # the last estimate of the previous chunk (for the successive differences)
        for chunk in data.sequence_chunks(sequence, max_frames=config.validation.max_frames):
            frames = chunk["frames"].to(device, non_blocking=True)  # (t, 1, 2, H, W)
            labels = chunk["labels"].to(device).float()
            aux = None if chunk.get("aux") is None else chunk["aux"].to(device)
            with _autocast(dtype, device):
                estimate, state = model(frames, state, aux=aux)
            estimate = estimate.float()
            err2 = (estimate - labels) ** 2
            n = err2.shape[0]
            att, rate = err2[..., :2].sum().item(), err2[..., 2:].sum().item()
            ref_att = ref_rate = 0.0
            if mean is not None:
                ref2 = (mean - labels) ** 2
                ref_att, ref_rate = ref2[..., :2].sum().item(), ref2[..., 2:].sum().item()
            series = estimate if previous is None else torch.cat((previous, estimate))
            diffs = (series[1:] - series[:-1]).abs()
            previous = estimate[-1:]
            sums += torch.tensor(
                [
                    0.5 * (w_att * att + w_rate * rate) / 2.0,
                    att,
                    rate,
                    n,
                    2 * n,
                    ref_att,
                    ref_rate,
                    diffs[..., :2].sum().item(),
                    diffs[..., 2:].sum().item(),
                    2 * diffs.shape[0],
                ],
                dtype=torch.float64,
            )
    sums = sum_over_ranks(sums.to(device), info).cpu()
    model.train()
    n_frames, n_values = sums[3].item(), sums[4].item()
    if n_frames == 0:
        return {}
    figures = {
        "loss": sums[0].item() / n_frames,
        "attitude_mse": sums[1].item() / n_values,
        "rate_mse": sums[2].item() / n_values,
        "attitude_rmse_deg": math.sqrt(sums[1].item() / n_values) * RAD_TO_DEG,
        "rate_rmse_dps": math.sqrt(sums[2].item() / n_values) * RAD_TO_DEG,
    }
    n_diffs = sums[9].item()
    if n_diffs > 0:
        figures["attitude_masd_deg"] = sums[7].item() / n_diffs * RAD_TO_DEG
        figures["rate_masd_dps"] = sums[8].item() / n_diffs * RAD_TO_DEG
    if mean is not None:
        ref_att, ref_rate = math.sqrt(sums[5].item() / n_values), math.sqrt(sums[6].item() / n_values)
        figures["attitude_ref_rmse_deg"] = ref_att * RAD_TO_DEG
        figures["rate_ref_rmse_dps"] = ref_rate * RAD_TO_DEG
        figures["attitude_ratio"] = math.sqrt(sums[1].item() / n_values) / max(ref_att, 1e-12)
        figures["rate_ratio"] = math.sqrt(sums[2].item() / n_values) / max(ref_rate, 1e-12)
    return figures


def _say(message: str) -> None:
    """A line above the progress bar, on stderr (stdout stays free for a command's output)."""
    from tqdm import tqdm

    tqdm.write(message, file=sys.stderr)


def _progress_bar(config: TrainConfig, info: DistInfo, total: int | None, initial: int):
    """Steps on a terminal; the postfix carries frames, loss, pace and the remaining time
    (:mod:`spiking_attitude.progress`), so tqdm's own estimate (which mixes in validation) is not shown."""
    from spiking_attitude import progress

    return progress.bar(
        total,
        "step",
        "train",
        enabled=config.run.progress and info.is_main,
        initial=initial,
        bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} steps [{elapsed}{postfix}]",
    )


def train(config: TrainConfig, out: str | Path, resume: bool = False) -> TrainResult:
    """Train as ``config`` says into the run directory ``out`` (continue it with ``resume``)."""
    from spiking_attitude import models
    from spiking_attitude.provenance import provenance
    from spiking_attitude.train.data_setup import build_training_data

    out = Path(out)
    # Checks that read nothing heavy come first: the device, the run directory and its config.
    first_device = resolve_device(config.run.device, DistInfo(), config.source)
    prepare_run_dir(out, config.to_plain(), resume, config.source, config_defaults())
    info = setup_distributed(first_device)
    threads_before = torch.get_num_threads()
    if config.run.threads is not None:  # restored below: no global side effect beyond this call
        torch.set_num_threads(config.run.threads)
    try:
        device = resolve_device(config.run.device, info, config.source)
        if device.type == "cuda":
            torch.cuda.set_device(device)
        record = read_checkpoint(out / "last.pt") if resume else None
        seed_everything(config.run.seed)
        model = models.build(config.model.name, **config.model.options)
        if record is not None and not models.same_model(record["model"], model_record(model)):
            raise InputError(
                record["_path"],
                "model",
                f"a checkpoint of the config's model {model_record(model)}",
                repr(record["model"]),
            )
        prov = provenance()
        prov["precision"] = describe_precision(config.run.amp, config.run.amp_dtype, device)
        if info.is_main:
            from spiking_attitude.train.data_setup import check_files

            prov["data"] = data_fingerprints(check_files(config), out)
        if record is None and config.model.init is not None:
            start = read_checkpoint(config.model.init)
            # the config check matched the variant and options; strict catches anything else
            model.load_state_dict(start["state_dict"], strict=True)
            prov["init"] = origin(start, relative_to=out, name=config.model.init)
            _say(f"train: initial weights from {config.model.init}")
        model = model.to(device)
        if config.run.channels_last:
            model = model.to(memory_format=torch.channels_last)
        data = build_training_data(config, info, expected_frame_shape=tuple(model.input_shape))
        if record is None and config.model.init is None:
            stats = data.label_stats
            if set_output_statistics(model, stats["label_mean"], stats["label_std"]):
                _say("train: outputs standardised by the training labels' mean and standard deviation")
        return Trainer(config, out, model, data, info, device, prov, record).run()
    finally:
        torch.set_num_threads(threads_before)
        teardown_distributed(info)


class Trainer:
    """One training run: holds the model, optimiser, progress and the carried recurrent state."""

    def __init__(self, config, out: Path, model, data, info: DistInfo, device, prov, record=None) -> None:
        self.config, self.out, self.model, self.data = config, out, model, data
        self.info, self.device, self.prov = info, device, prov
        optim_cfg, run_cfg = config.optim, config.run
        self.optimizer = torch.optim.Adam(
            model.parameters(), lr=optim_cfg.lr, weight_decay=optim_cfg.weight_decay
        )
        use_scaler = run_cfg.amp is True and run_cfg.amp_dtype == "float16" and device.type == "cuda"
        self.scaler = torch.amp.GradScaler("cuda") if use_scaler else None
        self.autocast_dtype = autocast_dtype(config, device)
        self.progress = Progress()
        self.label_stats = data.label_stats
        self.resumed = record is not None
        if record is not None:
            model.load_state_dict(record["state_dict"])
            self.optimizer.load_state_dict(record["optimizer"])
            if self.scaler is not None and record.get("scaler"):
                self.scaler.load_state_dict(record["scaler"])
            self.progress = Progress.from_dict(record["progress"])
            self.label_stats = record.get("data") or self.label_stats
            restore_rng(record["rng"])
        self.carry: tuple | None = None
        saved = self.progress.carry_state
        if saved is not None and len(saved) == info.world_size:
            # the state's NamedTuple from the interface every estimator has (speck has no state_type)
            state_type = type(model.initial_state(1))
            self.carry = state_type(*(s.to(device) for s in saved[info.rank]))
        self.progress.carry_state = None
        self.net = model
        if info.enabled:  # under torchrun, even with a single process
            ids = [device.index] if device.type == "cuda" else None
            self.net = torch.nn.parallel.DistributedDataParallel(model, device_ids=ids)
        self.last_path, self.best_path = out / "last.pt", out / "best.pt"
        self.validations: list[dict[str, float]] = []
        self.validation_seconds: list[float] = []  # wall time of each validation in this process
        self.plain_config = relative_paths(config.to_plain(), out)  # as config.yaml records it
        self.log: CsvLog | None = None
        self.tb = None
        self.total = optim_cfg.max_steps
        if optim_cfg.epochs is not None:
            by_epochs = optim_cfg.epochs * data.batches_per_epoch
            self.total = by_epochs if self.total is None else min(self.total, by_epochs)

    # ----------------------------------------------------------------------------------- outputs
    def _open_logs(self) -> None:
        if not self.info.is_main:
            return
        write_provenance(self.out, self.prov, self.resumed)
        keep = self.progress.step if self.resumed else None
        self.log = CsvLog(self.out / "metrics.csv", keep_until_step=keep)
        if self.config.run.tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self.tb = SummaryWriter(str(self.out / "tensorboard"), purge_step=keep)

    def _close_logs(self) -> None:
        if self.log is not None:
            self.log.close()
        if self.tb is not None:
            self.tb.close()

    def _record(self, kind: str, row: dict[str, float], **extra) -> None:
        if self.log is not None:
            p = self.progress
            self.log.write(
                kind=kind,
                epoch=p.epoch,
                step=p.step,
                wall_s=p.train_seconds,
                cpu_s=p.train_cpu_seconds,
                **extra,
                **row,
            )
        if self.tb is not None:
            for key, value in row.items():
                self.tb.add_scalar(f"{kind}/{key}", value, self.progress.step)

    def checkpoint(self, path: Path, metrics: dict[str, Any] | None = None) -> None:
        """Write ``path`` with everything the next step depends on (collective under DDP).

        Non-finite weights are never written: training stops instead, keeping the previous file.
        """
        if not all(
            torch.isfinite(t).all() for t in self.model.state_dict().values() if t.is_floating_point()
        ):
            raise TrainingDiverged(self.progress.step, "non-finite weights", self._kept())
        carried = None if self.carry is None else [s.detach().cpu() for s in self.carry]
        gathered = gather_objects(carried, self.info)
        self.progress.carry_state = None if any(c is None for c in gathered) else gathered
        if self.info.is_main:
            save_checkpoint(
                path,
                self.model,
                optimizer=self.optimizer,
                scaler=self.scaler,
                rng=capture_rng(),
                progress=self.progress.to_dict(),
                config=self.plain_config,
                data=self.label_stats,
                provenance=self.prov,
                metrics=metrics,
            )
        self.progress.carry_state = None

    def _validates(self) -> bool:
        return bool(self.config.validation.enabled and self.data.val_sequences)

    def _status(self, row: dict[str, float], seconds_per_step: float) -> str:
        """Frames, loss, pace, epoch and the remaining time of steps and validations."""
        from spiking_attitude import progress

        p = self.progress
        validations = 0
        if self._validates():
            every = self.config.validation.every_steps
            validations = progress.validations_left(
                p.step, self.total, every, self.data.batches_per_epoch, p.last_val_step
            )
        timed = self.validation_seconds
        left = progress.remaining_text(
            self.total - p.step, seconds_per_step, validations, sum(timed) / len(timed) if timed else None
        )
        return (
            f"{p.frames_seen:,} frames, loss {row['loss']:.4g}, {row['frames_per_s']:.0f} frames/s, "
            f"epoch {p.epoch}, left {left}"
        )

    def run_validation(self) -> None:
        """Validate, log, and keep best.pt when the validation loss improves."""
        p = self.progress
        p.last_val_step = p.step
        if not self._validates():
            return
        started = time.perf_counter()
        figures = validate(
            self.model,
            self.data,
            self.config,
            self.device,
            self.info,
            label_mean=(self.label_stats or {}).get("label_mean"),
        )
        self.validation_seconds.append(time.perf_counter() - started)
        if not figures:
            return
        self.validations.append({"step": p.step, **figures})
        improved = figures["loss"] < p.best_val_loss
        if improved:
            p.best_val_loss, p.best_step = figures["loss"], p.step
        self._record("val", figures)
        if improved:
            self.checkpoint(self.best_path, metrics={"validation": figures})
        if self.info.is_main and self.config.run.progress:
            _say(
                f"validation at step {p.step}: loss {figures['loss']:.4g}, attitude RMSE "
                f"{figures['attitude_rmse_deg']:.2f} deg, rate RMSE {figures['rate_rmse_dps']:.1f} deg/s"
                + (
                    f" ({figures['attitude_ratio']:.2f} / {figures['rate_ratio']:.2f} of the mean label's)"
                    if "attitude_ratio" in figures
                    else ""
                )
                + (" (best)" if improved else "")
            )

    def _kept(self) -> Path | None:
        return self.last_path if self.last_path.exists() else None

    # ----------------------------------------------------------------------------------- one step
    def train_step(self, batch: dict[str, Any], stop_requested: bool) -> tuple[dict[str, float], bool]:
        """One optimiser step on one window; returns its figures and whether any rank asked to stop."""
        optim_cfg = self.config.optim
        frames = batch["frames"].to(self.device, non_blocking=True)
        labels = batch["labels"].to(self.device, non_blocking=True)
        aux = batch.get("aux")
        aux = None if aux is None else aux.to(self.device, non_blocking=True)
        batch_size = frames.shape[1]
        if batch["reset"] or self.carry is None:
            state = self.model.initial_state(batch_size, device=self.device)
        else:
            state = detach_state(self.carry)
        with _autocast(self.autocast_dtype, self.device):
            estimate, state = self.net(frames, state, aux=aux)
        parts = weighted_mse(estimate, labels, optim_cfg.attitude_weight, optim_cfg.rate_weight)
        loss_value = parts.loss.item()
        flags = torch.tensor(
            [0.0 if math.isfinite(loss_value) else 1.0, float(stop_requested)], device=self.device
        )
        flags = any_rank(flags, self.info)
        if flags[0].item() > 0:  # before backward: the weights are still the last good ones
            raise TrainingDiverged(
                self.progress.step + 1, loss_value, self.last_path if self.last_path.exists() else None
            )
        self.optimizer.zero_grad(set_to_none=True)
        for group in self.optimizer.param_groups:
            group["lr"] = self.learning_rate(self.progress.step)
        clip = optim_cfg.grad_clip_norm
        if self.scaler is not None:
            self.scaler.scale(parts.loss).backward()
            if clip is not None:
                self.scaler.unscale_(self.optimizer)
                torch.nn.utils.clip_grad_norm_(self.model.parameters(), clip)
            self.scaler.step(self.optimizer)
            self.scaler.update()
        else:
            parts.loss.backward()
            if clip is not None:
                torch.nn.utils.clip_grad_norm_(self.model.parameters(), clip)
            self.optimizer.step()
        self.carry = detach_state(state)
        n_frames = frames.shape[0] * batch_size * self.info.world_size
        self.progress.step += 1
        self.progress.batch_in_epoch += 1
        self.progress.frames_seen += n_frames
        figures = {
            "loss": loss_value,
            "attitude_mse": parts.attitude_mse.item(),
            "rate_mse": parts.rate_mse.item(),
            "frames": n_frames,
        }
        return figures, flags[1].item() > 0

    def learning_rate(self, step: int) -> float:
        """The learning rate of update ``step`` (0-based): ``optim.schedule`` over the run's length."""
        o = self.config.optim
        return learning_rate(step, self.total, o.lr, o.schedule, o.warmup_steps, o.final_lr_fraction)

    # ----------------------------------------------------------------------------------- the loop
    def finished(self) -> bool:
        return self.progress.step >= self.total

    def run(self) -> TrainResult:
        p, run_cfg, every_val = self.progress, self.config.run, self.config.validation.every_steps
        self._open_logs()
        if not self.resumed:
            self.checkpoint(self.last_path)  # a "last good" checkpoint exists from the start
            if self.config.model.init is not None:
                self.run_validation()  # the starting weights' figure: best.pt is never worse than it
        bar = _progress_bar(self.config, self.info, self.total, p.step)
        lines = self.info.is_main and run_cfg.progress and bar.disable  # no terminal: plain lines
        session_steps, session_seconds = 0, 0.0
        window = _Window()
        status, signal_name = "finished", None
        self.net.train()
        try:
            with StopRequest() as stop:
                while not self.finished() and status == "finished":
                    t_prev, c_prev = time.perf_counter(), time.process_time()
                    for batch in self.data.batches(p.epoch, p.batch_in_epoch):
                        t_got = time.perf_counter()
                        figures, stop_now = self.train_step(batch, stop.requested)
                        t_done = time.perf_counter()
                        p.train_seconds += t_done - t_prev
                        p.train_cpu_seconds += time.process_time() - c_prev
                        session_steps, session_seconds = session_steps + 1, session_seconds + t_done - t_prev
                        window.add(figures, t_done - t_prev, t_got - t_prev)
                        bar.update(1)
                        if p.step % run_cfg.log_every == 0 or self.finished():
                            row = window.row()
                            self._record("train", row, lr=self.optimizer.param_groups[0]["lr"])
                            status_text = self._status(row, session_seconds / session_steps)
                            bar.set_postfix_str(status_text)
                            if lines:
                                _say(f"train: step {p.step}/{self.total}, {status_text}")
                            window = _Window()
                        if every_val is not None and p.step % every_val == 0:
                            self.run_validation()
                        if p.step % run_cfg.checkpoint_every == 0:
                            self.checkpoint(self.last_path)
                        if stop_now:
                            status, signal_name = "interrupted", stop.signal_name or "signal"
                            break
                        if self.finished():
                            break
                        t_prev, c_prev = time.perf_counter(), time.process_time()
                    else:  # the epoch's batches are exhausted: next epoch, fresh slices
                        p.epoch += 1
                        p.batch_in_epoch = 0
                        self.carry = None
                        if p.last_val_step != p.step:
                            self.run_validation()
                if status == "finished" and p.last_val_step != p.step:
                    self.run_validation()
                self.checkpoint(self.last_path)
        finally:
            bar.close()
            self._close_logs()
        return TrainResult(
            status=status,
            run_dir=self.out,
            progress=p,
            last=self.last_path,
            best=self.best_path if self.best_path.exists() else None,
            signal_name=signal_name,
            validation=self.validations,
            is_main=self.info.is_main,
        )


class _Window:
    """Running sums between two rows of metrics.csv."""

    def __init__(self) -> None:
        self.n, self.loss, self.att, self.rate, self.frames, self.seconds, self.wait = (
            0,
            0.0,
            0.0,
            0.0,
            0,
            0.0,
            0.0,
        )

    def add(self, figures: dict[str, float], seconds: float, wait: float) -> None:
        self.n += 1
        self.loss += figures["loss"]
        self.att += figures["attitude_mse"]
        self.rate += figures["rate_mse"]
        self.frames += int(figures["frames"])
        self.seconds += seconds
        self.wait += wait

    def row(self) -> dict[str, float]:
        n, seconds = max(self.n, 1), max(self.seconds, 1e-9)
        return {
            "loss": self.loss / n,
            "attitude_mse": self.att / n,
            "rate_mse": self.rate / n,
            "frames_per_s": self.frames / seconds,
            "data_wait_share": self.wait / seconds,
        }
