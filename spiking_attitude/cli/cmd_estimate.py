"""``spiking-attitude estimate --checkpoint C RECORDING --out FILE``: estimates for an unlabeled recording.

``RECORDING`` is a file or folder in any format ``events.read`` knows (our HDF5, event_flow, DSEC,
AEDAT 4, an Event Camera Dataset folder), a live network stream ``dv://HOST:PORT`` (dv-processing
``NetworkReader``: DV's network output or ``experiments/serve_recording.py``), or ``camera`` /
``camera:NAME`` for a USB camera. Writes ``FILE.csv``, ``FILE.h5``, ``FILE.json`` and plots
(``spiking_attitude.control.estimate_outputs``). ``--checkpoint`` is a checkpoint, a shipped name
(``vision``) or, with ``--backend onnxruntime``, an ``.onnx`` file from ``export onnx`` (a checkpoint is
exported on the fly).

A recording whose geometry does not give the model's input is an error naming both, unless
``--adapt crop-pad`` (with ``--subsample N``) asks for a centre crop / zero pad, which the outputs record.
Where the recording has an IMU gyro, the estimated rates are compared with it in the camera frame:
``--mount`` (R_cam_body; default the file's ``camera_mount``) and ``--imu-rotation`` (R_cam_imu; default
identity, stated as assumed) say how the axes relate.
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("recording", help="recording (any format), dv://HOST:PORT, or camera[:NAME]")
    parser.add_argument("--checkpoint", required=True, help="checkpoint file, pretrained name, or .onnx")
    parser.add_argument(
        "--out", required=True, help="output base name: writes OUT.csv, OUT.h5, OUT.json, plots"
    )
    parser.add_argument("--backend", choices=("torch", "onnxruntime"), default="torch")
    parser.add_argument("--window-ms", type=float, default=5.0, help="frame length = estimate period (5)")
    parser.add_argument("--adapt", choices=("none", "crop-pad"), default="none", help="geometry adaptation")
    parser.add_argument(
        "--subsample", type=int, default=None, help="with --adapt crop-pad: keep every N-th pixel"
    )
    parser.add_argument(
        "--mount", default=None, help="R_cam_body: downward, identity or 9 numbers (row-major)"
    )
    parser.add_argument("--imu-rotation", default=None, help="R_cam_imu: identity or 9 numbers (row-major)")
    parser.add_argument("--event-budget", type=int, default=None, help="most events per frame (burst policy)")
    parser.add_argument("--burst-policy", choices=("cap", "drop"), default="cap")
    parser.add_argument("--deadline-ms", type=float, default=None, help="latency allowed per frame (window)")
    parser.add_argument("--batch-ms", type=float, default=1.0, help="replay: batch length (1 ms)")
    parser.add_argument("--realtime", action="store_true", help="replay: pace the batches in real time")
    parser.add_argument("--duration", type=float, default=None, help="live: seconds to record")
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _stepper(args):
    """(stepper, model options, checkpoint description) for the chosen backend."""
    from pathlib import Path

    from spiking_attitude.control import RunnerStepper, TorchStepper
    from spiking_attitude.errors import InputError

    if str(args.checkpoint).endswith(".onnx"):
        if args.backend != "onnxruntime":
            raise InputError(args.checkpoint, "--backend", "onnxruntime for an .onnx file")
        from deployment.onnx import OnnxStreamingRunner

        runner = OnnxStreamingRunner(args.checkpoint, intra_op_threads=args.threads)
        spec = runner.model or {}
        return RunnerStepper(runner), dict(spec.get("options") or {}), {"onnx": Path(args.checkpoint).name}
    from spiking_attitude.train.checkpoint import build_model, origin, read_checkpoint

    record = read_checkpoint(args.checkpoint)
    model = build_model(record)
    described = origin(record, name=str(args.checkpoint))
    options = dict(record["model"].get("options") or {})
    if args.backend == "torch":
        return TorchStepper(model), options, described
    import tempfile

    from deployment.onnx import OnnxStreamingRunner, export_onnx

    with tempfile.TemporaryDirectory(prefix="estimate-onnx-") as tmp:  # the session holds the graph
        runner = OnnxStreamingRunner(
            export_onnx(model, Path(tmp) / "model.onnx"), intra_op_threads=args.threads
        )
    return RunnerStepper(runner), options, {**described, "backend": "onnxruntime (exported on the fly)"}


def _source(args):
    from spiking_attitude.control.sources import DvCameraSource, DvNetworkSource, RecordingReplay
    from spiking_attitude.errors import InputError

    rec = str(args.recording)
    if rec.startswith("dv://"):
        host, _, port = rec[5:].rpartition(":")
        if not host or not port.isdigit():
            raise InputError(rec, None, "a network stream as dv://HOST:PORT")
        return DvNetworkSource(host, int(port), duration_s=args.duration), {}
    if rec == "camera" or rec.startswith("camera:"):
        return DvCameraSource(rec.partition(":")[2], duration_s=args.duration), {}
    if args.duration is not None:
        raise InputError(
            None, "--duration", "a live source (dv://HOST:PORT or camera); a file plays to its end"
        )
    replay = RecordingReplay(rec, batch_us=round(args.batch_ms * 1000), realtime=args.realtime)
    return replay, replay.recording.attrs


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from spiking_attitude.cli.outputs import output_file
    from spiking_attitude.control import EngineConfig
    from spiking_attitude.control.estimate import (
        gyro_comparison,
        parse_rotation,
        plan_adaptation,
        run_estimates,
    )
    from spiking_attitude.control.estimate_outputs import output_base, write_outputs
    from spiking_attitude.errors import InputError
    from spiking_attitude.events.recording import camera_mount
    from spiking_attitude.progress import bar
    from spiking_attitude.provenance import provenance

    base = output_base(args.out)
    for suffix in (".csv", ".h5", ".json"):
        output_file(base.with_name(base.name + suffix))
    if args.window_ms <= 0 or args.batch_ms <= 0:
        raise InputError(None, "--window-ms/--batch-ms", "positive lengths in milliseconds")
    mount_arg = parse_rotation(args.mount, "--mount")
    imu_arg = parse_rotation(args.imu_rotation, "--imu-rotation")
    config = EngineConfig(
        window_us=round(args.window_ms * 1000),
        event_budget=args.event_budget,
        burst_policy=args.burst_policy,
        deadline_us=None if args.deadline_ms is None else round(args.deadline_ms * 1000),
    )
    if args.threads is not None:
        import torch

        torch.set_num_threads(args.threads)
    stepper, options, checkpoint = _stepper(args)
    source, attrs = _source(args)
    adaptation, geometry = plan_adaptation(
        source.width,
        source.height,
        attrs,
        stepper.input_shape,
        options,
        args.adapt,
        args.subsample,
        args.recording,
    )
    total = getattr(source, "end_us", None) if attrs else None
    progress = bar(None if total is None else total / 1e6, "s", "estimate", enabled=not args.no_progress)
    last = [0]

    def advance(t_us: int) -> None:
        progress.update((t_us - last[0]) / 1e6)
        last[0] = t_us

    try:
        result = run_estimates(source, stepper, config, adaptation, progress=advance)
    finally:
        progress.close()
    if result.values.shape[0] == 0:
        raise InputError(
            args.recording, "events", f"at least one whole {config.window_us} us frame of events"
        )
    summary = {
        "recording": str(args.recording),
        "source": type(source).__name__,
        "recording_size": [source.width, source.height],
        "checkpoint": checkpoint,
        "model_options": options,
        "geometry": geometry,
        "frames": int(result.values.shape[0]),
        "window_us": config.window_us,
        "columns": "roll, pitch [rad] (FRD body: roll right side down, pitch nose up), p, q [rad/s]",
        "engine": result.engine,
        "gyro": None,
        "provenance": provenance(),
    }
    gyro = None
    recording = getattr(source, "recording", None)
    if recording is not None and "imu/gyro" in recording.state:
        mount = mount_arg if mount_arg is not None else camera_mount(attrs, args.recording)
        imu = imu_arg if imu_arg is not None else np.eye(3)
        gyro = gyro_comparison(
            result.t_end_us,
            result.values,
            recording.state["imu/gyro"],
            config.window_us,
            mount,
            imu,
            args.recording,
        )
        gyro[0]["mount_source"] = (
            "--mount" if mount_arg is not None else "file camera_mount (default downward)"
        )
        gyro[0]["imu_rotation_source"] = (
            "--imu-rotation" if imu_arg is not None else "assumed identity (not given)"
        )
        gyro[0]["imu_frame_in_file"] = attrs.get("imu_frame")
        summary["gyro"] = gyro[0]
    files = write_outputs(args.out, result, summary, gyro, f"{args.recording} ({checkpoint})")
    lat = result.engine["latency_ms"]["total"]
    line = (
        f"{summary['frames']} estimates at {config.rate_hz:g} Hz; latency total p50 {lat['p50']:.2f} ms, "
        f"p99 {lat['p99']:.2f} ms; deadlines missed {result.engine['deadlines_missed']}; "
        f"bursts {result.engine['bursts']}"
    )
    if gyro is not None:
        ax = gyro[0]["axes"]
        line += "; vs gyro RMSE " + ", ".join(
            f"{k} {v['rmse_dps']:.1f} deg/s" for k, v in ax.items() if v["rmse_dps"] is not None
        )
    print(f"{line}; wrote {', '.join(str(p) for p in files.values())}")
    return 0
