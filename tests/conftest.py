"""Shared fixtures: small synthetic recordings written with our writer, and the real recordings.

- ``synthetic_recording`` (session): a 2 s file in our schema, stored at half resolution (320x240 of
  a 640x480 sensor), with ``fc/*`` and ``gt/*`` attitude and rate at 500 Hz, ``imu/gyro``/``imu/acc``
  at 1 kHz on their own clock, ``motors`` at 500 Hz, the default downward camera mount and a quad-X
  ``motor_positions`` attribute. Written in well under a second.
- ``make_recording``: a factory ``make_recording(name="x.h5", **options)`` for variants (see
  :func:`write_synthetic_recording` for the options).
- ``real_data``: the folder ``../shared/data/real`` (tests skip with a reason when it is absent).

The labels are analytic: roll = 0.3 sin(pi t), pitch = 0.2 sin(0.6 pi t + 0.5), yaw = 0.4 t (rad), and
the body rates are the exact Euler-rate transform of those, so tests can check interpolation
against closed forms.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from spiking_attitude.events import DOWNWARD_MOUNT, EventArray, RecordingWriter, Stream

REAL_DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "real"

#: PX4 quad-X motor order (front-right, rear-left, front-left, rear-right), body x, y [m].
QUAD_X_MOTORS = np.array([[0.078, 0.078], [-0.078, -0.078], [0.078, -0.078], [-0.078, 0.078]])


def synthetic_attitude(t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Roll, pitch, yaw [rad] and the body rates p, q, r [rad/s] at ``t_s`` (closed form)."""
    t = np.asarray(t_s, dtype=np.float64)
    roll, droll = 0.3 * np.sin(np.pi * t), 0.3 * np.pi * np.cos(np.pi * t)
    pitch, dpitch = 0.2 * np.sin(0.6 * np.pi * t + 0.5), 0.2 * 0.6 * np.pi * np.cos(0.6 * np.pi * t + 0.5)
    yaw, dyaw = 0.4 * t, np.full_like(t, 0.4)
    p = droll - np.sin(pitch) * dyaw
    q = np.cos(roll) * dpitch + np.sin(roll) * np.cos(pitch) * dyaw
    r = -np.sin(roll) * dpitch + np.cos(roll) * np.cos(pitch) * dyaw
    return np.column_stack([roll, pitch, yaw]), np.column_stack([p, q, r])


def write_synthetic_recording(
    path: str | Path,
    duration_s: float = 2.0,
    width: int = 320,
    height: int = 240,
    sensor: tuple[int, int] = (640, 480),
    event_rate: float = 2e5,
    state_rate_hz: float = 500.0,
    imu_rate_hz: float = 1000.0,
    mount: np.ndarray = DOWNWARD_MOUNT,
    motor_positions: np.ndarray | None = QUAD_X_MOTORS,
    streams: tuple[str, ...] = ("fc", "gt", "imu", "motors"),
    seed: int = 0,
    chunk: int = 50_000,
) -> Path:
    """A small recording in our schema (uniform random events; analytic labels)."""
    rng = np.random.default_rng(seed)
    duration_us = int(duration_s * 1e6)
    n = int(event_rate * duration_s)
    t = np.sort(rng.integers(0, duration_us, n))
    ev = EventArray.from_arrays(
        rng.integers(0, width, n), rng.integers(0, height, n), t, rng.integers(0, 2, n), width, height
    )
    attrs = {
        "source": "synthetic",
        "scene": "uniform noise",
        "seed": seed,
        "sensor_width": sensor[0],
        "sensor_height": sensor[1],
        "subsample": sensor[0] // width,
        "camera_mount": np.asarray(mount, dtype=np.float64),
        "duration_us": duration_us,
    }
    if motor_positions is not None:
        attrs["motor_positions"] = np.asarray(motor_positions, dtype=np.float64)
    t_state = np.arange(0, duration_us + 1, int(1e6 / state_rate_hz), dtype=np.int64)
    att, rate = synthetic_attitude(t_state * 1e-6)
    with RecordingWriter(path, width, height, attrs) as writer:
        for i0 in range(0, n, chunk):
            writer.append(ev[i0 : i0 + chunk])
        if "gt" in streams:
            writer.set_state("gt/attitude", Stream(t_state, att, "rad"))
            writer.set_state("gt/rate", Stream(t_state, rate, "rad/s"))
        if "fc" in streams:
            writer.set_state("fc/attitude", Stream(t_state, att + 0.01, "rad"))
            writer.set_state("fc/rate", Stream(t_state, rate + 0.02, "rad/s"))
        if "motors" in streams:
            phase = np.arange(4)[None, :]
            motors = 0.5 + 0.1 * np.sin(2 * np.pi * t_state[:, None] * 1e-6 + phase)
            writer.set_state("motors", Stream(t_state, motors, "1"))
        if "imu" in streams:
            t_imu = np.arange(0, duration_us + 1, int(1e6 / imu_rate_hz), dtype=np.int64) + 300
            _, gyro = synthetic_attitude(t_imu * 1e-6)
            acc = np.tile([0.0, 0.0, -9.81], (t_imu.shape[0], 1))
            writer.set_state("imu/gyro", Stream(t_imu, gyro, "rad/s"))
            writer.set_state("imu/acc", Stream(t_imu, acc, "m/s^2"))
    return Path(path)


@pytest.fixture
def one_torch_thread():
    """Torch's CPU threads spin against each other on a loaded 2-core machine (a step 20x slower);
    one thread makes a test's run time independent of the load. Restored afterwards. Files that run
    models use it with ``pytestmark = pytest.mark.usefixtures("one_torch_thread")``."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="session")
def synthetic_recording(tmp_path_factory) -> Path:
    return write_synthetic_recording(tmp_path_factory.mktemp("synthetic") / "synthetic.h5")


@pytest.fixture
def make_recording(tmp_path):
    def make(name: str = "recording.h5", **options) -> Path:
        return write_synthetic_recording(tmp_path / name, **options)

    return make


@pytest.fixture
def tiny_study_base(tmp_path, make_recording) -> Path:
    """``base.yaml`` of a study on three 1 s recordings ``s0.h5`` (train), ``s1.h5`` (validation) and
    ``s2.h5`` (for a test set), all in ``tmp_path``: `vision` at a 32x24 crop, batch 2, for the
    tests of ``experiments/run_study.py`` and of what reads its output."""
    import yaml

    for i in range(3):
        make_recording(f"s{i}.h5", duration_s=1.0, width=160, height=120, event_rate=5e4, seed=i)
    base = {
        "model": {"name": "vision", "options": {"resolution": "quarter", "crop": [32, 24]}},
        "data": {"train": ["s0.h5"], "val": ["s1.h5"]},
        "optim": {"batch_size": 2, "max_steps": 50, "lr": 1e-3},
        "validation": {"max_frames": 40},
        "run": {"threads": 1, "progress": False, "checkpoint_every": 2},
    }
    path = tmp_path / "base.yaml"
    path.write_text(yaml.safe_dump(base))
    return path


@pytest.fixture(scope="session")
def real_data() -> Path:
    if not REAL_DATA.is_dir():
        pytest.skip(f"real recordings not found at {REAL_DATA} (../shared/data/real from the repository)")
    return REAL_DATA


@pytest.fixture
def served_recording():
    """``serve(path) -> (host, port, process)``: experiments/serve_recording.py in a process of its own
    (a dv-processing NetworkWriter on 127.0.0.1, a free port), stopped at the end of the test."""
    import os
    import socket
    import subprocess
    import sys
    import time

    root = Path(__file__).resolve().parents[1]
    procs = []

    def serve(path, realtime: bool = True):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        cmd = [
            sys.executable,
            str(root / "experiments" / "serve_recording.py"),
            str(path),
            "--port",
            str(port),
        ]
        if not realtime:
            cmd.append("--as-fast-as-possible")
        env = {
            **os.environ,
            "PYTHONPATH": os.pathsep.join(filter(None, [str(root), os.environ.get("PYTHONPATH")])),
        }
        proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, env=env)
        procs.append(proc)
        line = proc.stderr.readline()  # "serving ..." once the writer listens
        assert line.startswith("serving"), line
        time.sleep(0.2)
        return "127.0.0.1", port, proc

    yield serve
    for proc in procs:
        try:
            proc.wait(timeout=120)
        except subprocess.TimeoutExpired:
            proc.kill()
