"""Event sources for the streaming engine: a recording replayed, the simulator, a live camera.

Every source is an iterable of :class:`~spiking_attitude.events.EventArray` batches in time order on
a clock that starts at 0 (microseconds), with ``width``, ``height`` and ``name``; ``end_us`` is the
stream's end when it is known (after iteration for a live stream).

- :class:`RecordingReplay`: every format ``events.read`` knows (our HDF5, event_flow, DSEC, AEDAT 4,
  Event Camera Dataset folders), cut into batches of ``batch_us``; optionally paced in real time.
- :class:`SimulatedCamera`: the event-camera simulator along a simulated flight (open loop; the
  closed loop in :mod:`~spiking_attitude.control.closed_loop` drives the camera itself).
- :class:`DvNetworkSource`: a ``dv.io.NetworkReader`` stream (DV software, or a ``NetworkWriter``
  such as :class:`NetworkReplay`, which serves a recording on a TCP port).
- :class:`DvCameraSource`: a USB camera through ``dv.io.CameraCapture``.

Design choices:
- Sources know nothing of frames or models: the engine bins, so the same source feeds ``estimate``,
  tests and benchmarks, and a live stream and its recording give the same frames.
- Live clocks are Unix microseconds; a live source subtracts the first event's time (kept as
  ``t_origin_us``), so windows are aligned to the stream's start as they are to a file's.
- dv-processing is imported inside the live sources only (DESIGN.md: optional heavy dependencies are
  imported where needed, with a message naming what to install).
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from spiking_attitude.errors import InputError
from spiking_attitude.events import EventArray, Recording, read_recording


def _require_dv():
    try:
        import dv_processing as dv
    except ImportError as error:  # pragma: no cover - depends on the environment
        raise ImportError(
            "live event cameras need dv-processing: pip install 'spiking-attitude[aedat]' (dv-processing)"
        ) from error
    return dv


def batches(ev: EventArray, batch_us: int, t_start_us: int = 0) -> Iterator[EventArray]:
    """``ev`` in consecutive batches of ``batch_us`` of the stream clock (empty ones skipped)."""
    if len(ev) == 0:
        return
    edges = np.arange(t_start_us, int(ev.t[-1]) + batch_us + 1, batch_us, dtype=np.int64)
    cut = np.searchsorted(ev.t, edges, side="left")
    for i0, i1 in zip(cut[:-1].tolist(), cut[1:].tolist()):
        if i1 > i0:
            yield ev[i0:i1]


class RecordingReplay:
    """A recording in any supported format, as batches of ``batch_us`` (``realtime``: paced)."""

    def __init__(
        self,
        path: str | os.PathLike[str],
        batch_us: int = 1000,
        realtime: bool = False,
        sensor_size: tuple[int, int] | None = None,
    ) -> None:
        if int(batch_us) <= 0:
            raise InputError(None, "batch_us", "a positive batch length in microseconds", str(batch_us))
        self.path = Path(path)
        self.name = str(path)
        self.batch_us = int(batch_us)
        self.realtime = bool(realtime)
        self.recording: Recording = read_recording(self.path, sensor_size=sensor_size)
        ev = self.recording.events
        self.width, self.height = ev.width, ev.height
        self.end_us = max(
            int(ev.t[-1]) + 1 if len(ev) else 0, int(self.recording.attrs.get("duration_us", 0))
        )

    def __iter__(self) -> Iterator[EventArray]:
        started = time.perf_counter()
        for batch in batches(self.recording.events, self.batch_us):
            if self.realtime:
                wait = batch.t[-1] * 1e-6 - (time.perf_counter() - started)
                if wait > 0:
                    time.sleep(wait)
            yield batch


class SimulatedCamera:
    """The event-camera simulator along a simulated flight, as a source (open loop)."""

    def __init__(
        self, scene: str, duration_s: float, seed: int = 0, resolution: str = "half", chunk_events: int = 4096
    ) -> None:
        from spiking_attitude.sim import CameraModel, EventCameraSimulator, build_scene, simulate_flight

        world = build_scene(scene, 0)
        self.camera = CameraModel.at_resolution(resolution)
        self.flight = simulate_flight(float(duration_s), int(seed), world.envelope)
        self.simulator = EventCameraSimulator(world, self.camera, seed=int(seed))
        self.width, self.height = self.camera.width, self.camera.height
        self.end_us = int(self.flight.t_us[-1])
        self.name = f"sim:{scene}:{seed}"
        self.chunk_events = int(chunk_events)

    def __iter__(self) -> Iterator[EventArray]:
        yield from self.simulator.run(self.flight.pose_at, self.end_us, chunk_events=self.chunk_events)


def _events_from_store(store: Any, width: int, height: int, origin: int) -> EventArray:
    a = store.numpy()
    return EventArray.from_arrays(a["x"], a["y"], a["timestamp"] - origin, a["polarity"], width, height)


class _DvLive:
    """Shared loop of the dv-processing live sources: batches until the stream stops or ``duration_s``."""

    reader: Any

    def __init__(self, duration_s: float | None, idle_timeout_s: float) -> None:
        self.duration_s = duration_s
        self.idle_timeout_s = float(idle_timeout_s)
        self.t_origin_us: int | None = None
        self.end_us = 0
        self.width, self.height = (int(v) for v in self.reader.getEventResolution())

    def __iter__(self) -> Iterator[EventArray]:
        last_data = time.perf_counter()
        while self.reader.isRunning():
            store = self.reader.getNextEventBatch()
            if store is None or store.size() == 0:
                if time.perf_counter() - last_data > self.idle_timeout_s:
                    return
                time.sleep(0.0005)
                continue
            last_data = time.perf_counter()
            if self.t_origin_us is None:
                self.t_origin_us = int(store.getLowestTime())
            ev = _events_from_store(store, self.width, self.height, self.t_origin_us)
            if self.duration_s is not None and int(ev.t[-1]) >= self.duration_s * 1e6:
                ev = ev.between(0, int(self.duration_s * 1e6))
                if len(ev):
                    self.end_us = int(ev.t[-1]) + 1
                    yield ev
                return
            self.end_us = int(ev.t[-1]) + 1
            yield ev


class DvNetworkSource(_DvLive):
    """Events from a ``dv.io.NetworkReader`` on ``host:port`` (DV's network output, a NetworkWriter)."""

    def __init__(
        self, host: str, port: int, duration_s: float | None = None, idle_timeout_s: float = 5.0
    ) -> None:
        dv = _require_dv()
        try:
            self.reader = dv.io.NetworkReader(host, int(port))
        except Exception as error:
            raise InputError(
                f"{host}:{port}", None, "a dv-processing event stream to connect to", str(error)
            ) from None
        if not self.reader.isEventStreamAvailable():
            raise InputError(f"{host}:{port}", "stream", "an event stream", "none")
        self.name = f"dv://{host}:{port}"
        super().__init__(duration_s, idle_timeout_s)


class DvCameraSource(_DvLive):
    """Events from a USB camera (``dv.io.CameraCapture``; ``name`` selects one camera, "" the first)."""

    def __init__(
        self, camera: str = "", duration_s: float | None = None, idle_timeout_s: float = 5.0
    ) -> None:
        dv = _require_dv()
        try:
            self.reader = dv.io.CameraCapture(camera)
        except Exception as error:
            raise InputError(camera or "camera", None, "an attached iniVation camera", str(error)) from None
        self.name = f"camera:{camera or self.reader.getCameraName()}"
        super().__init__(duration_s, idle_timeout_s)


class NetworkReplay:
    """Serve a recording's events with a ``dv.io.NetworkWriter`` on ``host:port`` (a stand-in for a
    camera on the network: DV's output module speaks the same protocol). Run it in a process of its own
    (``experiments/serve_recording.py``), not beside a reader in the same process: dv-processing's I/O
    threads call back into Python, and a writer or reader destroyed while the other's I/O thread waits
    for the GIL deadlocks.

    Events go out in batches of ``batch_us`` on the recording's original clock (``t_origin_us`` added
    back), paced in real time unless ``realtime=False``; sending starts when the first client has
    connected (or after ``wait_client_s``). Use as a context manager; :meth:`wait` joins the sender.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        host: str = "127.0.0.1",
        port: int = 0,
        batch_us: int = 1000,
        realtime: bool = True,
        wait_client_s: float = 10.0,
    ) -> None:
        dv = _require_dv()
        recording = read_recording(path)
        self.events = recording.events
        self.origin = int(recording.attrs.get("t_origin_us", 0))
        self.batch_us, self.realtime, self.wait_client_s = int(batch_us), bool(realtime), float(wait_client_s)
        resolution = (self.events.width, self.events.height)
        name = str(recording.attrs.get("camera_name", "replay"))
        self.host, self.port = host, int(port) if port else _free_port(host)
        self.writer = dv.io.NetworkWriter(
            host, self.port, dv.io.Stream.EventStream(0, "events", name, resolution)
        )
        self.sent = 0
        # stores are built before any client connects, so sending is not slowed by Python loops
        self._stores = []
        for batch in batches(self.events, self.batch_us):
            store = dv.EventStore()
            for t, x, y, p in zip(batch.t.tolist(), batch.x.tolist(), batch.y.tolist(), batch.p.tolist()):
                store.push_back(t + self.origin, x, y, bool(p))
            self._stores.append((int(batch.t[-1]), len(batch), store))
        self._thread = threading.Thread(target=self._send, daemon=True)

    def __enter__(self) -> NetworkReplay:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.wait()

    def wait(self, timeout: float | None = 30.0) -> None:
        self._thread.join(timeout)

    def _send(self) -> None:
        deadline = time.perf_counter() + self.wait_client_s
        while self.writer.getClientCount() == 0 and time.perf_counter() < deadline:
            time.sleep(0.005)
        started = time.perf_counter()
        for t_last, n, store in self._stores:
            if self.realtime:
                wait = t_last * 1e-6 - (time.perf_counter() - started)
                if wait > 0:
                    time.sleep(wait)
            self.writer.writeEvents(store)
            self.sent += n
        # let the queue drain before the writer goes away with the thread's owner
        deadline = time.perf_counter() + 5.0
        while self.writer.getQueuedPacketCount() > 0 and time.perf_counter() < deadline:
            time.sleep(0.005)


def _free_port(host: str) -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])
