"""Estimates for a recording without labels: geometry check or adaptation, the engine, the gyro check.

``plan_adaptation`` decides how a recording's pixels reach the model's input; ``run_estimates`` streams
a source through the :class:`~spiking_attitude.control.StreamingEngine`; ``gyro_comparison`` compares
the estimated rates with a recording's IMU gyro. ``spiking-attitude estimate`` writes the outputs
(:mod:`~spiking_attitude.control.estimate_outputs`).

Design choices:
- **Geometry is checked, never guessed.** By default the frames are made as in training: the model's
  resolution option relative to the file's ``sensor_width`` (``data.sequence.relative_subsample``), then
  the model's crop. If that does not give the model's input size, the error names both geometries.
  Only on request (``adapt="crop-pad"``) is the recording subsampled by an integer (``subsample``, by
  default the largest that keeps both sides at least the model's), then centre-cropped where larger and
  zero-padded (centred) where smaller; the adaptation is recorded in every output. A 160x120 crop model
  needs no fisheye rim, so a centre crop of a different lens is closest to what it was trained on; a
  full-field model on another lens sees another field of view, which the output states.
- **Gyro comparison in the camera frame** (OpenCV: x right, y down, z along the optical axis). The
  network's p, q are body rates (FRD); ``omega_cam = R_cam_body omega_body`` needs r too unless the
  optical axis is the body z axis (a downward camera), which is required here, so the camera-frame x and
  y rates follow from p and q alone. The gyro is rotated into the camera frame with ``R_cam_imu``, which
  the user must give for their camera (identity when the IMU's axes are the camera's; the output says
  whether it was given or assumed). Gyro samples are averaged over each frame's window, the interval
  the estimate describes.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from spiking_attitude.control.engine import EngineConfig, InputAdaptation, Stepper, StreamingEngine
from spiking_attitude.errors import InputError
from spiking_attitude.events import DOWNWARD_MOUNT, Stream

ADAPT_MODES = ("none", "crop-pad")


def plan_adaptation(
    width: int,
    height: int,
    attrs: dict[str, Any],
    model_input: tuple[int, int, int],
    model_options: dict[str, Any],
    adapt: str = "none",
    subsample: int | None = None,
    source: str | os.PathLike[str] | None = None,
) -> tuple[InputAdaptation, dict[str, Any]]:
    """How the recording's pixels reach the model (module docstring), and a record of it."""
    from spiking_attitude.data.sequence import relative_subsample
    from spiking_attitude.events.frames import FrameGeometry

    if adapt not in ADAPT_MODES:
        raise InputError(None, "--adapt", f"one of {', '.join(ADAPT_MODES)}", repr(adapt))
    _, mh, mw = (int(v) for v in model_input)
    resolution = str(model_options.get("resolution", "half"))
    crop = model_options.get("crop")
    crop = None if crop is None else (int(crop[0]), int(crop[1]))
    sensor = (int(attrs.get("sensor_width", width)), int(attrs.get("sensor_height", height)))
    record: dict[str, Any] = {
        "recording_size": [int(width), int(height)],
        "recording_sensor_size": list(sensor),
        "model_input_size": [mw, mh],
        "model_resolution": resolution,
        "model_crop": None if crop is None else list(crop),
        "mode": adapt,
    }
    if adapt == "none":
        if subsample is not None:
            raise InputError(None, "--subsample", "--adapt crop-pad (an adaptation must be asked for)")
        found = f"a {width}x{height} recording (sensor {sensor[0]}x{sensor[1]})"
        try:
            s = relative_subsample(resolution, attrs, int(width), source)
            size = FrameGeometry(int(width), int(height), s, crop).size
        except InputError:
            s, size = None, None
        if size != (mw, mh):
            made = (
                "" if size is None else f", which at {resolution} resolution gives {size[0]}x{size[1]} frames"
            )
            raise InputError(
                source,
                "geometry",
                f"frames of the model's {mw}x{mh} ({resolution} resolution of a 640x480 sensor, "
                f"crop {crop}); "
                "pass --adapt crop-pad (and --subsample N) for a centre crop or pad",
                found + made,
            )
        adaptation = InputAdaptation(subsample=s, crop=crop)
        record.update(adaptation.describe(), adapted=False, note="frames made as in training")
        return adaptation, record
    if subsample is None:
        subsample = max(1, min(int(width) // mw, int(height) // mh))
        record["subsample_chosen"] = "largest integer keeping both sides at least the model's"
    if int(subsample) < 1:
        raise InputError(None, "--subsample", "a positive integer", str(subsample))
    s = int(subsample)
    sw, sh = -(-int(width) // s), -(-int(height) // s)
    cw, ch = min(sw, mw), min(sh, mh)
    crop_used = None if (cw, ch) == (sw, sh) else (cw, ch)
    px, py = mw - cw, mh - ch
    pad = None if px == py == 0 else (px // 2, py // 2, px - px // 2, py - py // 2)
    adaptation = InputAdaptation(subsample=s, crop=crop_used, pad=pad)
    record.update(
        adaptation.describe(),
        adapted=True,
        subsampled_size=[sw, sh],
        note="centre crop where the subsampled recording is larger than the model's input, centred zero "
        "padding where smaller; the field of view differs from the training camera's unless the lenses match",
    )
    return adaptation, record


@dataclass
class EstimateRun:
    """What :func:`run_estimates` produced."""

    t_end_us: np.ndarray  # (N,) frame end times on the stream clock
    values: np.ndarray  # (N, 4) roll, pitch [rad], p, q [rad/s]
    n_events: np.ndarray  # (N,)
    dropped: np.ndarray  # (N,) bool: the burst policy dropped the frame
    latency_ms: np.ndarray  # (N, 3) accumulate, infer, total
    engine: dict[str, Any]  # EngineStats.report() and the config


def run_estimates(
    source, stepper: Stepper, config: EngineConfig, adaptation: InputAdaptation, progress=None
) -> EstimateRun:
    """Stream ``source`` through a fresh engine (reset state) to its end."""
    engine = StreamingEngine(stepper, config, source.width, source.height, adaptation)  # initial state
    out = []
    for batch in source:
        out += engine.push(batch)
        if progress is not None and len(batch):
            progress(int(batch.t[-1]))
    out += engine.finish(int(source.end_us))
    report = engine.stats.report()
    report["config"] = {
        "window_us": config.window_us,
        "rate_hz": config.rate_hz,
        "event_budget": config.event_budget,
        "burst_policy": config.burst_policy,
        "deadline_us": config.deadline,
        "backend": stepper.backend,
    }
    return EstimateRun(
        t_end_us=np.array([e.t_end_us for e in out], dtype=np.int64),
        values=np.array([e.values for e in out], dtype=np.float64).reshape(-1, 4),
        n_events=np.array([e.n_events for e in out], dtype=np.int64),
        dropped=np.array([e.dropped for e in out], dtype=bool),
        latency_ms=np.array([(e.accumulate_s, e.infer_s, e.total_s) for e in out], dtype=np.float64).reshape(
            -1, 3
        )
        * 1e3,
        engine=report,
    )


def parse_rotation(text: str | None, option: str) -> np.ndarray | None:
    """A rotation matrix from ``"downward"``, ``"identity"`` or nine comma-separated numbers (row-major)."""
    if text is None:
        return None
    if text == "downward":
        return DOWNWARD_MOUNT.copy()
    if text == "identity":
        return np.eye(3)
    try:
        values = np.array([float(v) for v in text.split(",")])
    except ValueError:
        values = np.zeros(0)
    if values.shape != (9,):
        raise InputError(
            None, option, "'downward', 'identity' or 9 comma-separated numbers (row-major)", repr(text)
        )
    r = values.reshape(3, 3)
    if not np.allclose(r @ r.T, np.eye(3), atol=1e-4) or np.linalg.det(r) < 0:
        raise InputError(None, option, "a proper rotation matrix (R R^T = I, det = +1)", repr(text))
    return r


def gyro_comparison(
    t_end_us: np.ndarray,
    values: np.ndarray,
    gyro: Stream,
    window_us: int,
    mount: np.ndarray,
    imu_to_camera: np.ndarray,
    source: str | None = None,
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Network rates against the gyro in the camera frame (module docstring): metrics and arrays."""
    if abs(mount[0, 2]) > 1e-6 or abs(mount[1, 2]) > 1e-6:
        raise InputError(
            source,
            "camera_mount",
            "a camera whose optical axis is the body z axis (downward) for the gyro comparison",
        )
    net_cam = values[:, 2:4] @ mount[:2, :2].T  # (N, 2): camera x, y rates from p, q
    gyro_cam = gyro.values.astype(np.float64) @ imu_to_camera.T  # (M, 3)
    t = gyro.t
    lo = np.searchsorted(t, t_end_us - window_us, side="left")
    hi = np.searchsorted(t, t_end_us, side="left")
    centre = (t_end_us - window_us / 2).astype(np.float64)
    interp = np.column_stack([np.interp(centre, t.astype(np.float64), gyro_cam[:, j]) for j in range(3)])
    csum = np.vstack([np.zeros((1, 3)), np.cumsum(gyro_cam, axis=0)])
    n = (hi - lo)[:, None]
    mean = np.where(n > 0, (csum[hi] - csum[lo]) / np.maximum(n, 1), interp)
    inside = (t_end_us - window_us >= t[0]) & (t_end_us <= t[-1])
    ref = mean[inside, :2]
    est = net_cam[inside]
    deg = 180.0 / np.pi
    axes: dict[str, Any] = {}
    for j, name in enumerate(("camera_x", "camera_y")):
        e = (est[:, j] - ref[:, j]) * deg
        ok = est.shape[0] > 2 and np.std(est[:, j]) > 0 and np.std(ref[:, j]) > 0
        axes[name] = {
            "rmse_dps": float(np.sqrt(np.mean(e**2))) if e.size else None,
            "bias_dps": float(np.mean(e)) if e.size else None,
            "std_dps": float(np.std(e)) if e.size else None,
            "gyro_mean_dps": float(np.mean(ref[:, j]) * deg) if e.size else None,
            "gyro_std_dps": float(np.std(ref[:, j]) * deg) if e.size else None,
            "pearson_r": float(np.corrcoef(est[:, j], ref[:, j])[0, 1]) if ok else None,
        }
    metrics = {
        "frame": "camera (OpenCV): x right, y down, z along the optical axis",
        "estimate_to_camera": "omega_cam[x, y] = R_cam_body[:2, :2] @ (p, q); "
        "R_cam_body from --mount or the file",
        "gyro_to_camera": "omega_cam = R_cam_imu @ gyro; R_cam_imu from --imu-rotation",
        "gyro_sampling": "mean of the gyro samples inside each frame's window",
        "mount_R_cam_body": mount.tolist(),
        "R_cam_imu": imu_to_camera.tolist(),
        "frames_compared": int(inside.sum()),
        "gyro_rate_hz": gyro.rate_hz,
        "axes": axes,
    }
    arrays = {"t_end_us": t_end_us[inside], "estimate_cam": est, "gyro_cam": ref}
    return metrics, arrays
