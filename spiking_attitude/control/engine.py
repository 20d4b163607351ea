"""The streaming engine: event batches in time order -> one estimate per frame period.

::

    engine = StreamingEngine(TorchStepper(model), EngineConfig(window_us=5000), width=320, height=240)
    for batch in source:                         # EventArray batches in time order, any size
        for estimate in engine.push(batch):      # every frame finished by this batch
            roll, pitch, p, q = estimate.values
    engine.finish(t_end_us)                      # the frames up to the end of the stream
    print(engine.stats.report())                 # latency percentiles, deadlines, bursts

Per frame the engine counts events into a :class:`~spiking_attitude.events.FrameAccumulator` frame
(geometry adaptation included: subsample, centred crop, centred zero padding), runs the model's
``step`` through a :class:`Stepper` (torch or onnxruntime) and returns an :class:`EngineEstimate`
with the frame's end time and the time each stage took.

Design choices:
- **Pure accounting, thin engine.** What the engine decides per window (the event budget) and what it
  counts (latency samples, missed deadlines, bursts) are plain dataclasses and functions
  (:func:`apply_event_budget`, :class:`EngineStats`), tested on their own; the engine only joins the
  accumulator and the stepper.
- **Latency per stage.** ``accumulate`` is the time spent binning the events of the batches that
  contributed to a frame (split evenly over the frames a batch finishes), ``infer`` the model step, and
  ``total`` the time from the moment the batch that finished the frame was handed to :meth:`push`
  until the estimate is out (it includes the wait behind earlier frames of the same batch); these are
  wall-clock times. ``infer_cpu`` is the CPU time of the model step in the calling thread, which on a
  loaded machine (other processes taking the cores) separates the model's cost from the wait. A frame
  whose ``total`` exceeds ``deadline_us`` (default: one frame period, the time before the next frame is
  due) is a *missed deadline*: counted and reported, never waited on or retried, so the loop never
  blocks. A backlog (the engine fell behind a live source) is bounded by ``max_backlog_frames``: the
  oldest finished frames beyond it are dropped unseen and counted, the newest are run.
- **Burst policy.** A window with more events than ``event_budget`` is a burst (flicker, a camera
  shaken hard). ``"cap"`` keeps the first ``event_budget`` events of the window and discards the rest
  (the tail of the burst; the frame is still run); ``"drop"`` discards the whole window's frame: the
  model is not stepped (its state is not advanced by an outlier), the previous estimate is repeated
  and marked ``dropped``. Both count the bursts and the events discarded. ``event_budget=None``
  (default) has no budget.
- **Warm-up**: the engine compiles the binning kernel and runs one model step when it is built (then
  starts from the initial state), so the latency statistics are the steady state's, not a compiler's.
- **State is reset only on request** (:meth:`StreamingEngine.reset`): a gap in the stream, a burst or a
  missed deadline never resets the recurrent memory; an empty window is a zero frame, as in training.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from spiking_attitude.errors import InputError
from spiking_attitude.events import EventArray, FrameAccumulator

BURST_POLICIES = ("cap", "drop")
STAGES = ("accumulate", "infer", "total", "infer_cpu")
PERCENTILES = (50, 90, 99, 99.9)


# ------------------------------------------------------------------------------------------ config


@dataclass(frozen=True)
class EngineConfig:
    """How the engine makes frames and what it counts (module docstring)."""

    window_us: int = 5000  # frame length = estimate period
    event_budget: int | None = None  # most events per window before the burst policy applies
    burst_policy: str = "cap"  # "cap" or "drop"
    deadline_us: int | None = None  # total latency allowed per frame (None: one window)
    max_backlog_frames: int | None = None  # finished frames kept when the engine fell behind (None: all)
    t_start_us: int = 0  # window 0 starts here on the stream's clock

    def __post_init__(self) -> None:
        if int(self.window_us) <= 0:
            raise InputError(
                None, "window_us", "a positive frame length in microseconds", str(self.window_us)
            )
        if self.event_budget is not None and int(self.event_budget) < 1:
            raise InputError(None, "event_budget", "a positive number of events per window or None")
        if self.burst_policy not in BURST_POLICIES:
            raise InputError(
                None, "burst_policy", f"one of {', '.join(BURST_POLICIES)}", repr(self.burst_policy)
            )
        if self.deadline_us is not None and int(self.deadline_us) <= 0:
            raise InputError(None, "deadline_us", "a positive deadline in microseconds or None")
        if self.max_backlog_frames is not None and int(self.max_backlog_frames) < 1:
            raise InputError(None, "max_backlog_frames", "at least 1 frame or None")

    @property
    def deadline(self) -> int:
        return int(self.deadline_us if self.deadline_us is not None else self.window_us)

    @property
    def rate_hz(self) -> float:
        return 1e6 / self.window_us


# ------------------------------------------------------------------------------------------ adaptation


@dataclass(frozen=True)
class InputAdaptation:
    """How a recording's pixels reach the model's input: subsample, centred crop, centred zero pad.

    ``crop`` is ``(w, h)`` in subsampled pixels (None: the whole subsampled image); ``pad`` is
    ``(left, top, right, bottom)`` zero pixels added around it (None: none).
    """

    subsample: int = 1
    crop: tuple[int, int] | None = None
    pad: tuple[int, int, int, int] | None = None

    def describe(self) -> dict[str, Any]:
        return {
            "subsample": int(self.subsample),
            "crop": None if self.crop is None else list(self.crop),
            "pad_left_top_right_bottom": None if self.pad is None else list(self.pad),
        }


def padded(frames: np.ndarray, pad: tuple[int, int, int, int] | None) -> np.ndarray:
    """``(T, 2, h, w)`` frames with ``pad = (left, top, right, bottom)`` zero pixels around them."""
    if pad is None:
        return frames
    left, top, right, bottom = pad
    out = np.zeros(
        (*frames.shape[:2], frames.shape[2] + top + bottom, frames.shape[3] + left + right), frames.dtype
    )
    out[:, :, top : top + frames.shape[2], left : left + frames.shape[3]] = frames
    return out


# ------------------------------------------------------------------------------------------ steppers


class Stepper(Protocol):
    """One model step on one frame: ``reset()``, ``__call__(frame (1, 2, H, W) float32) -> (4,)``."""

    input_shape: tuple[int, int, int]
    backend: str

    def reset(self) -> None: ...

    def __call__(self, frame: np.ndarray) -> np.ndarray: ...


class TorchStepper:
    """A torch estimator through :class:`~spiking_attitude.models.StreamingEstimator` (eval mode,
    inference mode, channels-last; the caller's model is not modified)."""

    backend = "torch"

    def __init__(self, model: Any, precision: str = "float32") -> None:
        import torch

        from spiking_attitude.models import StreamingEstimator

        self._torch = torch
        self.streamer = StreamingEstimator(model, precision=precision)
        self.input_shape = tuple(int(v) for v in model.input_shape)
        if getattr(model, "aux_size", 0):
            raise InputError(None, "model", "an estimator without auxiliary inputs (events only)", model.name)

    def reset(self) -> None:
        self.streamer.reset()

    def __call__(self, frame: np.ndarray) -> np.ndarray:
        estimate = self.streamer(self._torch.from_numpy(frame))
        return estimate[0].numpy().astype(np.float64)


class RunnerStepper:
    """Any runner with ``initial_state(batch_size)`` and ``step(frame, state) -> (estimate, state)``
    on numpy arrays, such as ``deployment.onnx.OnnxStreamingRunner`` (onnxruntime)."""

    def __init__(self, runner: Any, backend: str = "onnxruntime") -> None:
        self.runner = runner
        self.backend = backend
        self.input_shape = tuple(int(v) for v in runner.input_shape)
        if getattr(runner, "aux_size", 0):
            raise InputError(getattr(runner, "path", None), "aux", "an estimator without auxiliary inputs")
        self.state = runner.initial_state(1)

    def reset(self) -> None:
        self.state = self.runner.initial_state(1)

    def __call__(self, frame: np.ndarray) -> np.ndarray:
        estimate, self.state = self.runner.step(frame, self.state)
        return np.asarray(estimate, dtype=np.float64)[0]


# ------------------------------------------------------------------------------------------ accounting


def apply_event_budget(
    ev: EventArray, seen: dict[int, int], window_us: int, t_start_us: int, budget: int | None
) -> tuple[EventArray, dict[int, int], list[int]]:
    """Keep at most ``budget`` events per window (the first ones), given ``seen`` counts so far.

    Returns the kept events, the updated per-window counts of *arrived* events, and the windows that
    crossed the budget with this batch. Pure: ``seen`` is not modified.
    """
    seen = dict(seen)
    if len(ev) == 0:
        return ev, seen, []
    windows = (ev.t - t_start_us) // window_us
    keep = np.ones(len(ev), dtype=bool)
    crossed = []
    bounds = np.flatnonzero(np.diff(windows)) + 1
    starts = np.concatenate([[0], bounds])
    stops = np.concatenate([bounds, [len(ev)]])
    for i0, i1 in zip(starts.tolist(), stops.tolist()):
        k = int(windows[i0])
        before = seen.get(k, 0)
        seen[k] = before + (i1 - i0)
        if budget is not None and seen[k] > budget:
            if before <= budget:
                crossed.append(k)
            keep[i0 + max(0, budget - before) : i1] = False
    if keep.all():
        return ev, seen, crossed
    return ev[keep], seen, crossed


def percentiles_ms(samples_s: list[float] | np.ndarray) -> dict[str, float | None]:
    """``p50, p90, p99, p99.9, max, mean`` of latency samples in seconds, as milliseconds."""
    a = np.asarray(samples_s, dtype=np.float64) * 1e3
    if a.size == 0:
        return {**{f"p{p:g}": None for p in PERCENTILES}, "max": None, "mean": None}
    out = {f"p{p:g}": float(np.percentile(a, p)) for p in PERCENTILES}
    out["max"] = float(a.max())
    out["mean"] = float(a.mean())
    return out


@dataclass
class EngineStats:
    """What the engine did: latency samples per stage, deadlines, bursts, drops."""

    frames: int = 0  # frames finished (run, dropped by the burst policy or by the backlog bound)
    estimates: int = 0  # model steps run
    events_in: int = 0
    events_discarded: int = 0  # by the burst policy
    bursts: int = 0  # windows over the event budget
    burst_frames_dropped: int = 0  # "drop" policy: frames not run
    backlog_frames_dropped: int = 0  # frames skipped because the engine fell behind
    deadlines_missed: int = 0
    resets: int = 0
    latency_s: dict[str, list[float]] = field(default_factory=lambda: {s: [] for s in STAGES})

    def record(
        self, accumulate_s: float, infer_s: float, total_s: float, deadline_s: float, infer_cpu_s: float = 0.0
    ) -> bool:
        """Add one frame's stage times; True when its deadline was missed."""
        for name, value in zip(STAGES, (accumulate_s, infer_s, total_s, infer_cpu_s)):
            self.latency_s[name].append(float(value))
        missed = total_s > deadline_s
        self.deadlines_missed += int(missed)
        return missed

    def report(self) -> dict[str, Any]:
        return {
            "frames": self.frames,
            "estimates": self.estimates,
            "events_in": self.events_in,
            "events_discarded": self.events_discarded,
            "bursts": self.bursts,
            "burst_frames_dropped": self.burst_frames_dropped,
            "backlog_frames_dropped": self.backlog_frames_dropped,
            "deadlines_missed": self.deadlines_missed,
            "resets": self.resets,
            "latency_ms": {name: percentiles_ms(values) for name, values in self.latency_s.items()},
        }


@dataclass(frozen=True)
class EngineEstimate:
    """One estimate: roll, pitch [rad], p, q [rad/s] for the frame ``[t_end_us - window, t_end_us)``."""

    index: int  # frame index on the stream clock
    t_end_us: int
    values: np.ndarray  # (4,)
    n_events: int  # events counted into the frame
    dropped: bool  # the burst policy dropped the frame: values repeat the previous estimate
    accumulate_s: float
    infer_s: float
    total_s: float
    deadline_missed: bool


# ------------------------------------------------------------------------------------------ engine


class StreamingEngine:
    """Joins a frame accumulator and a :class:`Stepper` (module docstring)."""

    def __init__(
        self,
        stepper: Stepper,
        config: EngineConfig,
        width: int,
        height: int,
        adaptation: InputAdaptation | None = None,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.stepper = stepper
        self.config = config
        self.adaptation = adaptation or InputAdaptation()
        self.clock = clock
        self.accumulator = FrameAccumulator(
            width,
            height,
            window_us=config.window_us,
            subsample=self.adaptation.subsample,
            crop=self.adaptation.crop,
            t_start_us=config.t_start_us,
            dtype=np.float32,
        )
        shape = padded(np.zeros((1, *self.accumulator.frame_shape), np.float32), self.adaptation.pad).shape[
            1:
        ]
        if tuple(shape) != tuple(stepper.input_shape):
            raise InputError(
                None,
                "input geometry",
                f"frames of the model's shape {tuple(stepper.input_shape)}",
                f"{tuple(shape)} from a {width}x{height} stream with {self.adaptation.describe()}",
            )
        self._warm_up()
        self.stats = EngineStats()
        self._seen: dict[int, int] = {}
        self._over: set[int] = set()
        self._counted: dict[int, int] = {}
        self._pending_accumulate_s = 0.0
        self._last = np.zeros(4)

    def _warm_up(self) -> None:
        """Compile the binning kernel and run one model step before the stream, so the first frames'
        latency is the steady state's (numba compiles, or loads its cache, on the first call), then start
        from the model's initial state."""
        g = self.accumulator.geometry
        scratch = FrameAccumulator(g.width, g.height, 1000, g.subsample, g.crop, dtype=np.float32)
        scratch.push(EventArray.from_arrays([0], [0], [0], [1], g.width, g.height))
        scratch.flush(1000)
        frame = padded(scratch.pop(), self.adaptation.pad)
        self.stepper(np.zeros_like(frame[:1]))
        self.stepper.reset()

    @property
    def width(self) -> int:
        return self.accumulator.geometry.width

    @property
    def height(self) -> int:
        return self.accumulator.geometry.height

    def reset(self) -> None:
        """Back to the model's initial state (the only place the state is reset)."""
        self.stepper.reset()
        self._last = np.zeros(4)
        self.stats.resets += 1

    def push(self, ev: EventArray) -> list[EngineEstimate]:
        """Add a batch (time order); returns the estimates of the frames it finished."""
        arrived = self.clock()
        cfg = self.config
        self.stats.events_in += len(ev)
        kept, self._seen, crossed = apply_event_budget(
            ev, self._seen, cfg.window_us, cfg.t_start_us, cfg.event_budget
        )
        self.stats.bursts += len(crossed)
        self._over.update(crossed)
        self.stats.events_discarded += len(ev) - len(kept)
        if len(kept):
            windows, counts = np.unique((kept.t - cfg.t_start_us) // cfg.window_us, return_counts=True)
            for k, c in zip(windows.tolist(), counts.tolist()):
                self._counted[k] = self._counted.get(k, 0) + c
        t0 = self.clock()
        self.accumulator.push(kept if len(kept) else EventArray.empty(ev.width, ev.height))
        if len(ev):
            self.accumulator.flush(int(ev.t[-1]))
        return self._run_finished(arrived, self.clock() - t0)

    def advance_to(self, t_us: int) -> list[EngineEstimate]:
        """Declare that no event before ``t_us`` will come; returns the frames that finishes."""
        arrived = self.clock()
        self.accumulator.flush(int(t_us))
        return self._run_finished(arrived, self.clock() - arrived)

    def finish(self, t_end_us: int) -> list[EngineEstimate]:
        """End of the stream at ``t_end_us``: frames ending at or before it (a partial last window is
        left out: a frame must cover its whole window)."""
        return self.advance_to(t_end_us)

    def _run_finished(self, arrived: float, accumulate_s: float) -> list[EngineEstimate]:
        cfg = self.config
        t0 = self.clock()
        first = self.accumulator.next_index
        frames = padded(self.accumulator.pop(), self.adaptation.pad)
        accumulate_s += self.clock() - t0
        n = frames.shape[0]
        if n == 0:
            self._pending_accumulate_s += accumulate_s
            return []
        share = (accumulate_s + self._pending_accumulate_s) / n
        self._pending_accumulate_s = 0.0
        start = 0
        if cfg.max_backlog_frames is not None and n > cfg.max_backlog_frames:
            start = n - cfg.max_backlog_frames
            self.stats.backlog_frames_dropped += start
            self.stats.frames += start
        out = []
        deadline_s = cfg.deadline * 1e-6
        for j in range(start, n):
            k = first + j
            dropped = k in self._over and cfg.burst_policy == "drop"
            t_infer, cpu_infer = self.clock(), time.thread_time()
            if dropped:
                values = self._last.copy()
                self.stats.burst_frames_dropped += 1
            else:
                values = self.stepper(frames[j : j + 1])
                self._last = values
                self.stats.estimates += 1
            now = self.clock()
            infer_s = now - t_infer
            total_s = now - arrived
            missed = self.stats.record(share, infer_s, total_s, deadline_s, time.thread_time() - cpu_infer)
            self.stats.frames += 1
            out.append(
                EngineEstimate(
                    index=k,
                    t_end_us=cfg.t_start_us + (k + 1) * cfg.window_us,
                    values=values,
                    n_events=self._counted.pop(k, 0),
                    dropped=dropped,
                    accumulate_s=share,
                    infer_s=infer_s,
                    total_s=total_s,
                    deadline_missed=missed,
                )
            )
            self._over.discard(k)
            self._seen.pop(k, None)
        for k in range(first, first + start):
            self._over.discard(k)
            self._seen.pop(k, None)
            self._counted.pop(k, None)
        return out
