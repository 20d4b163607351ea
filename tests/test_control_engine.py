"""The streaming engine: estimates equal the model run on batch frames; bursts, deadlines, backlog,
resets; sources (replay of every format, the loopback dv-processing network stream, the simulator)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch

from spiking_attitude import models
from spiking_attitude.control import (
    EngineConfig,
    InputAdaptation,
    StreamingEngine,
    TorchStepper,
    apply_event_budget,
)
from spiking_attitude.control.engine import padded, percentiles_ms
from spiking_attitude.control.sources import DvNetworkSource, RecordingReplay, batches
from spiking_attitude.errors import InputError
from spiking_attitude.events import EventArray, to_frames


@pytest.fixture(scope="module")
def model():
    torch.manual_seed(0)
    return models.build("vision", resolution="quarter").eval()


def random_events(n: int, duration_us: int, width: int = 160, height: int = 120, seed: int = 0) -> EventArray:
    rng = np.random.default_rng(seed)
    t = np.sort(rng.integers(0, duration_us, n))
    return EventArray.from_arrays(
        rng.integers(0, width, n), rng.integers(0, height, n), t, rng.integers(0, 2, n), width, height
    )


def reference(model, frames: np.ndarray) -> np.ndarray:
    with torch.inference_mode():
        ys, _ = model(torch.from_numpy(frames.astype(np.float32))[:, None], model.initial_state(1))
    return ys[:, 0].numpy()


def run_engine(engine: StreamingEngine, ev: EventArray, batch_us: int, end_us: int):
    out = []
    for batch in batches(ev, batch_us):
        out += engine.push(batch)
    out += engine.finish(end_us)
    return out


@pytest.mark.parametrize("batch_us", [300, 5000, 17000])
def test_streamed_estimates_equal_the_model_on_batch_frames(model, batch_us):
    ev = random_events(20000, 60000)
    engine = StreamingEngine(TorchStepper(model), EngineConfig(window_us=5000), 160, 120)
    out = run_engine(engine, ev, batch_us, 60000)
    want = reference(model, to_frames(ev, 5000, n_frames=12))
    assert [e.index for e in out] == list(range(12))
    assert [e.t_end_us for e in out] == [5000 * (k + 1) for k in range(12)]
    assert sum(e.n_events for e in out) == len(ev)
    np.testing.assert_allclose(np.stack([e.values for e in out]), want, atol=1e-5)
    report = engine.stats.report()
    assert report["estimates"] == 12 and report["frames"] == 12
    for stage in ("accumulate", "infer", "total", "infer_cpu"):
        lat = report["latency_ms"][stage]
        assert lat["p50"] is not None and 0 <= lat["p50"] <= lat["p99"] <= lat["max"]


def test_gaps_and_bursts_never_reset_the_state(model):
    # a silent gap of 30 ms: zero frames are stepped, the memory carries on (no reset)
    a, b = random_events(3000, 10000, seed=1), random_events(3000, 10000, seed=2)
    b = EventArray.from_arrays(b.x, b.y, b.t + 40000, b.p, 160, 120)
    ev = EventArray.from_arrays(*(np.concatenate([getattr(a, n), getattr(b, n)]) for n in "xytp"), 160, 120)
    engine = StreamingEngine(TorchStepper(model), EngineConfig(), 160, 120)
    out = run_engine(engine, ev, 1000, 50000)
    np.testing.assert_allclose(
        np.stack([e.values for e in out]), reference(model, to_frames(ev, 5000, n_frames=10)), atol=1e-5
    )
    assert engine.stats.resets == 0
    engine.reset()  # on request only
    assert engine.stats.resets == 1
    again = run_engine(engine, EventArray.from_arrays(ev.x, ev.y, ev.t + 50000, ev.p, 160, 120), 1000, 100000)
    np.testing.assert_allclose(again[0].values, out[0].values, atol=1e-5)


def test_event_budget_is_pure_and_keeps_the_first_events():
    ev = EventArray.from_arrays(
        np.zeros(10), np.zeros(10), [0, 1, 2, 3, 4, 5000, 5001, 5002, 5003, 5004], np.ones(10), 4, 4
    )
    kept, seen, crossed = apply_event_budget(ev[:3], {}, 5000, 0, 4)
    assert len(kept) == 3 and seen == {0: 3} and crossed == []
    kept, seen2, crossed = apply_event_budget(ev[3:], seen, 5000, 0, 4)
    assert seen == {0: 3}  # not modified
    assert kept.t.tolist() == [3, 5000, 5001, 5002, 5003] and seen2 == {0: 5, 1: 5} and crossed == [0, 1]
    kept, _, crossed = apply_event_budget(ev, {}, 5000, 0, None)
    assert len(kept) == 10 and crossed == []


def test_a_burst_is_capped_or_dropped_and_counted(model):
    calm = random_events(2000, 20000, seed=3)
    burst = random_events(30000, 5000, seed=4)  # 30k events in window 2
    burst = EventArray.from_arrays(burst.x, burst.y, burst.t + 10000, burst.p, 160, 120)
    parts = [calm.between(0, 10000), burst, calm.between(10000, 20000)]
    order = np.argsort(np.concatenate([p.t for p in parts]), kind="stable")
    ev = EventArray.from_arrays(
        *(np.concatenate([getattr(p, n) for p in parts])[order] for n in "xytp"), 160, 120
    )
    n_burst = int(((ev.t >= 10000) & (ev.t < 15000)).sum())

    capped = StreamingEngine(
        TorchStepper(model), EngineConfig(event_budget=5000, burst_policy="cap"), 160, 120
    )
    out = run_engine(capped, ev, 1000, 20000)
    assert capped.stats.bursts == 1 and capped.stats.events_discarded == n_burst - 5000
    assert out[2].n_events == 5000 and not out[2].dropped and capped.stats.estimates == 4
    # the capped window holds the first 5000 events of the burst
    keep = np.ones(len(ev), bool)
    idx = np.flatnonzero((ev.t >= 10000) & (ev.t < 15000))
    keep[idx[5000:]] = False
    want = reference(model, to_frames(ev[keep], 5000, n_frames=4))
    np.testing.assert_allclose(np.stack([e.values for e in out]), want, atol=1e-5)

    dropping = StreamingEngine(
        TorchStepper(model), EngineConfig(event_budget=5000, burst_policy="drop"), 160, 120
    )
    out = run_engine(dropping, ev, 1000, 20000)
    assert dropping.stats.bursts == 1 and dropping.stats.burst_frames_dropped == 1
    assert out[2].dropped and np.array_equal(out[2].values, out[1].values) and dropping.stats.estimates == 3
    # the dropped frame did not advance the state: frame 3 sees frames 0, 1 and 3 only
    frames = to_frames(ev, 5000, n_frames=4)
    want = reference(model, frames[[0, 1, 3]])
    np.testing.assert_allclose(out[3].values, want[2], atol=1e-5)


def test_missed_deadlines_are_counted_not_waited_on(model):
    ev = random_events(5000, 30000)
    strict = StreamingEngine(TorchStepper(model), EngineConfig(deadline_us=1), 160, 120)
    out = run_engine(strict, ev, 5000, 30000)
    assert strict.stats.deadlines_missed == len(out) == 6 and all(e.deadline_missed for e in out)
    loose = StreamingEngine(TorchStepper(model), EngineConfig(deadline_us=60_000_000), 160, 120)
    out = run_engine(loose, ev, 5000, 30000)
    assert loose.stats.deadlines_missed == 0 and len(out) == 6


def test_a_backlog_is_bounded_and_counted(model):
    ev = random_events(5000, 50000)
    engine = StreamingEngine(TorchStepper(model), EngineConfig(max_backlog_frames=2), 160, 120)
    out = engine.push(ev) + engine.finish(50000)  # one batch finishes 9 frames at once, then 1
    assert [e.index for e in out] == [7, 8, 9]
    assert engine.stats.backlog_frames_dropped == 7 and engine.stats.frames == 10


def test_geometry_must_match_the_model_unless_adapted(model):
    with pytest.raises(InputError, match=r"\(2, 120, 160\).*240x180"):
        StreamingEngine(TorchStepper(model), EngineConfig(), 240, 180)
    adapt = InputAdaptation(subsample=1, crop=(160, 120))
    StreamingEngine(TorchStepper(model), EngineConfig(), 240, 180, adaptation=adapt)
    pad = InputAdaptation(subsample=2, crop=(120, 90), pad=(20, 15, 20, 15))
    engine = StreamingEngine(TorchStepper(model), EngineConfig(), 240, 180, adaptation=pad)
    ev = random_events(4000, 10000, 240, 180)
    out = run_engine(engine, ev, 1000, 10000)
    frames = padded(to_frames(ev, 5000, subsample=2, n_frames=2), (20, 15, 20, 15))
    assert frames.shape[1:] == (2, 120, 160) and frames[:, :, :15].sum() == 0
    np.testing.assert_allclose(np.stack([e.values for e in out]), reference(model, frames), atol=1e-5)


def test_percentiles():
    p = percentiles_ms(np.arange(1, 101) * 1e-3)
    assert p["p50"] == pytest.approx(50.5) and p["max"] == 100.0
    assert percentiles_ms([])["p99"] is None


def test_onnxruntime_backend_matches_torch(model, tmp_path):
    pytest.importorskip("onnxruntime")
    from deployment.onnx import OnnxStreamingRunner, export_onnx
    from spiking_attitude.control import RunnerStepper

    path = export_onnx(model, tmp_path / "m.onnx")
    ev = random_events(5000, 20000)
    a = run_engine(StreamingEngine(TorchStepper(model), EngineConfig(), 160, 120), ev, 2000, 20000)
    stepper = RunnerStepper(OnnxStreamingRunner(path, intra_op_threads=1))
    b = run_engine(StreamingEngine(stepper, EngineConfig(), 160, 120), ev, 2000, 20000)
    np.testing.assert_allclose(np.stack([e.values for e in a]), np.stack([e.values for e in b]), atol=1e-4)


# ----------------------------------------------------------------------------- sources


def test_replay_reads_every_format_the_readers_know(real_data, tmp_path):
    ecd = RecordingReplay(real_data / "ecd_shapes_rotation", batch_us=2000)
    assert (ecd.width, ecd.height) == (240, 180)
    got = list(ecd)
    assert sum(len(b) for b in got) == 30000
    assert all(b.t[0] >= a.t[-1] for a, b in itertools.pairwise(got))
    dvx = RecordingReplay(real_data / "dvxplorer_lite" / "static_imu.aedat4")
    assert (dvx.width, dvx.height) == (320, 240) and sum(len(b) for b in dvx) == 111954
    assert "imu/gyro" in dvx.recording.state


def test_loopback_network_stream_of_a_real_recording(real_data, served_recording):
    """A dv.io.NetworkWriter (experiments/serve_recording.py) replays the real DVXplorer recording on
    127.0.0.1; a NetworkReader source receives every event, in order, with the recording's timing."""
    pytest.importorskip("dv_processing")
    path = real_data / "dvxplorer_lite" / "static_imu.aedat4"
    host, port, proc = served_recording(path, realtime=False)
    source = DvNetworkSource(host, port, idle_timeout_s=5.0)
    got = list(source)
    size = (source.width, source.height)
    del source  # disconnects: the server exits once its client has left
    assert "sent 111954 events" in proc.stderr.read()
    ev = RecordingReplay(path).recording.events
    assert size == (320, 240)
    assert sum(len(b) for b in got) == len(ev)
    t = np.concatenate([b.t for b in got])
    np.testing.assert_array_equal(t, ev.t - ev.t[0])
    np.testing.assert_array_equal(np.concatenate([b.x for b in got]), ev.x)


def test_the_simulator_as_a_source(model):
    from spiking_attitude.control.sources import SimulatedCamera

    source = SimulatedCamera("arena", 0.1, seed=1, resolution="quarter")
    engine = StreamingEngine(TorchStepper(model), EngineConfig(), source.width, source.height)
    out = []
    for chunk in source:
        out += engine.push(chunk)
    out += engine.finish(source.end_us)
    assert [e.index for e in out] == list(range(20))
    counted = sum(e.n_events for e in out)
    assert 0 < counted <= engine.stats.events_in  # an event at exactly 100 ms opens frame 20
