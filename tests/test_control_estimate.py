"""``spiking-attitude estimate`` on the real recordings and on the loopback network stream; the wrong
geometry is an error naming both sizes, the crop/pad adaptation is recorded; the gyro comparison."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from spiking_attitude.cli.main import main
from spiking_attitude.control.engine import InputAdaptation
from spiking_attitude.control.estimate import gyro_comparison, parse_rotation, plan_adaptation
from spiking_attitude.errors import InputError
from spiking_attitude.events import DOWNWARD_MOUNT, Stream

QUARTER = (2, 120, 160)
OPTIONS = {"resolution": "quarter", "crop": None}


def test_geometry_is_checked_then_adapted_on_request():
    # our simulator's half-resolution file: quarter frames by subsampling 2, as in training
    adaptation, record = plan_adaptation(320, 240, {"sensor_width": 640}, QUARTER, OPTIONS)
    assert adaptation == InputAdaptation(subsample=2) and not record["adapted"]
    # a 240x180 DAVIS: an error naming both geometries
    with pytest.raises(InputError, match=r"160x120.*240x180"):
        plan_adaptation(240, 180, {"sensor_width": 240}, QUARTER, OPTIONS, source="ecd")
    adaptation, record = plan_adaptation(240, 180, {"sensor_width": 240}, QUARTER, OPTIONS, adapt="crop-pad")
    assert adaptation == InputAdaptation(subsample=1, crop=(160, 120)) and record["adapted"]
    adaptation, _ = plan_adaptation(240, 180, {}, QUARTER, OPTIONS, adapt="crop-pad", subsample=2)
    assert adaptation == InputAdaptation(subsample=2, crop=None, pad=(20, 15, 20, 15))
    with pytest.raises(InputError, match="--adapt crop-pad"):
        plan_adaptation(320, 240, {"sensor_width": 640}, QUARTER, OPTIONS, subsample=2)


def test_gyro_comparison_in_the_camera_frame():
    # body rates p = 0.3, q = -0.2 rad/s; downward mount: camera x = body y, camera y = -body x
    t = np.arange(0, 100_000, 1000)
    gyro_cam = np.tile([-0.2, -0.3, 0.0], (len(t), 1))  # what a camera-aligned IMU reads
    est_t = np.arange(5000, 95_001, 5000)
    values = np.tile([0.0, 0.0, 0.3, -0.2], (len(est_t), 1))
    metrics, arrays = gyro_comparison(
        est_t, values, Stream(t, gyro_cam, "rad/s"), 5000, DOWNWARD_MOUNT, np.eye(3)
    )
    for axis in metrics["axes"].values():
        assert axis["rmse_dps"] == pytest.approx(0.0, abs=1e-4)
    np.testing.assert_allclose(arrays["estimate_cam"], arrays["gyro_cam"], atol=1e-6)
    # a wrong IMU rotation shows up as an error
    flip = parse_rotation("-1,0,0,0,-1,0,0,0,1", "--imu-rotation")
    metrics, _ = gyro_comparison(est_t, values, Stream(t, gyro_cam, "rad/s"), 5000, DOWNWARD_MOUNT, flip)
    assert metrics["axes"]["camera_x"]["rmse_dps"] == pytest.approx(2 * np.degrees(0.2), rel=1e-3)
    with pytest.raises(InputError, match="rotation"):
        parse_rotation("1,0,0,0,1,0,0,0,2", "--mount")


def test_wrong_geometry_fails_before_work(real_data, tmp_path, capsys):
    out = tmp_path / "ecd"
    assert (
        main(
            ["estimate", "--checkpoint", "vision", str(real_data / "ecd_shapes_rotation"), "--out", str(out)]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert "160x120" in err and "240x180" in err and "--adapt crop-pad" in err
    assert not list(tmp_path.iterdir())


def test_estimate_on_the_real_recordings(real_data, tmp_path):
    out = tmp_path / "ecd.csv"
    args = ["estimate", "--checkpoint", "vision", str(real_data / "ecd_shapes_rotation"), "--out", str(out)]
    assert main([*args, "--adapt", "crop-pad", "--no-progress"]) == 0
    rows = np.loadtxt(out, delimiter=",", skiprows=1, ndmin=2)
    summary = json.loads((tmp_path / "ecd.json").read_text())
    assert rows.shape[1] == 7 and rows.shape[0] == summary["frames"] >= 20
    assert summary["geometry"]["crop"] == [160, 120] and summary["geometry"]["adapted"]
    assert summary["engine"]["latency_ms"]["total"]["p50"] > 0 and summary["gyro"] is None
    with h5py.File(tmp_path / "ecd.h5") as f:
        assert f["estimates/attitude"].shape == (rows.shape[0], 2)
        assert json.loads(f.attrs["summary"])["geometry"]["crop"] == [160, 120]
    assert (tmp_path / "ecd_traces.png").stat().st_size > 0

    out = tmp_path / "dvx"
    path = real_data / "dvxplorer_lite" / "static_imu.aedat4"
    assert (
        main(["estimate", "--checkpoint", "vision", str(path), "--out", str(out), "--adapt", "crop-pad"]) == 0
    )
    summary = json.loads((tmp_path / "dvx.json").read_text())
    assert summary["geometry"]["subsample"] == 2 and summary["geometry"]["crop"] is None
    gyro = summary["gyro"]
    assert gyro["frames_compared"] >= 100 and gyro["imu_rotation_source"].startswith("assumed identity")
    # the camera is static: the gyro reads below 0.02 rad/s (README)
    assert abs(gyro["axes"]["camera_x"]["gyro_mean_dps"]) < 1.2
    assert gyro["axes"]["camera_x"]["rmse_dps"] is not None and (tmp_path / "dvx_gyro.png").is_file()


def test_estimate_on_the_loopback_network_stream(real_data, tmp_path, served_recording):
    """experiments/serve_recording.py (a NetworkWriter on 127.0.0.1) replays the real DVXplorer
    recording in real time; the command reads it through dv.io.NetworkReader like a live camera."""
    pytest.importorskip("dv_processing")
    host, port, proc = served_recording(real_data / "dvxplorer_lite" / "static_imu.aedat4")
    out = str(tmp_path / "live")
    args = ["--out", out, "--adapt", "crop-pad", "--duration", "10"]
    assert main(["estimate", "--checkpoint", "vision", f"dv://{host}:{port}", *args]) == 0
    summary = json.loads((tmp_path / "live.json").read_text())
    assert summary["source"] == "DvNetworkSource" and summary["recording_size"] == [320, 240]
    assert summary["frames"] >= 100 and summary["engine"]["events_in"] == 111954
    assert "sent 111954 events" in proc.stderr.read()


def test_onnxruntime_backend_from_the_command_line(real_data, tmp_path):
    pytest.importorskip("onnxruntime")
    rec = str(real_data / "ecd_shapes_rotation")
    for backend in ("torch", "onnxruntime"):
        args = [
            "estimate",
            "--checkpoint",
            "vision",
            rec,
            "--out",
            str(tmp_path / backend),
            "--adapt",
            "crop-pad",
        ]
        assert main([*args, "--backend", backend]) == 0
    a = np.loadtxt(tmp_path / "torch.csv", delimiter=",", skiprows=1, ndmin=2)
    b = np.loadtxt(tmp_path / "onnxruntime.csv", delimiter=",", skiprows=1, ndmin=2)
    np.testing.assert_allclose(a, b, atol=1e-4)
    assert (
        json.loads((tmp_path / "onnxruntime.json").read_text())["engine"]["config"]["backend"]
        == "onnxruntime"
    )
