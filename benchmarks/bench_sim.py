"""Event-camera simulator: seconds per simulated second per scene and resolution, where the time goes,
and the ratio against the code before the speed-up of issue 17, measured in the same run.

For each scene and resolution, ``simulate_sequence`` writes the same real flight (the scene's envelope
and pilot profile, seed ``--seed``) twice into a temporary file: once with the current event camera and
once with the frozen copy of the code before the speed-up (:mod:`spiking_attitude.sim.reference`),
in alternating order per repeat, after a short warm-up run of each that loads or compiles the numba
kernels. Reported per run:
  - ``wall/s`` and ``cpu/s``: wall and process-CPU seconds per simulated second of the whole sequence
    (scene build, flight, camera, writing). On a shared machine the CPU figure is the guide; wall time
    also counts the time spent waiting for a core;
  - ``x cpu``, ``x wall``: reference time over current time (the speed-up), same sequence, same run;
  - the share of the current code's CPU time per stage: ``flight`` (scene build, dynamics, control,
    IMU, estimator), ``render`` (whole-image renders), ``subst`` (per-pixel sub-steps), ``events``
    (the event model), ``sort`` (noise, time ordering), ``pose`` (trajectory look-ups), ``write``
    (HDF5), ``other`` (the rest of the camera loop);
  - renders and sub-step samples per simulated second, the event rate, and ``same``: whether both
    codes gave identical events (counts per polarity and per pixel, and every timestamp).

Run:  python benchmarks/bench_sim.py --quick          (arena, half resolution, 2 s, 1 repeat)
      python benchmarks/bench_sim.py --seconds 4 --repeats 1 --resolutions half quarter
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

STAGES = ("flight", "render", "substeps", "events", "noise_sort", "pose", "write", "other")


def run_case(scene: str, seconds: float, seed: int, resolution: str, path: Path, camera_simulator) -> dict:
    from spiking_attitude.events import read_recording
    from spiking_attitude.sim.simulate import simulate_sequence

    t, c = time.perf_counter(), time.process_time()
    rep = simulate_sequence(
        scene, seconds, seed, resolution, path, progress=False, report=True, camera_simulator=camera_simulator
    )
    wall, cpu = time.perf_counter() - t, time.process_time() - c
    cam = rep.camera
    stage_cpu = cam.get("cpu_seconds", cam["seconds"])  # the reference times wall clock only
    parts = {
        "flight": rep.cpu_seconds["flight"] + rep.cpu_seconds["scene"],
        "write": rep.cpu_seconds["write"],
    }
    parts.update({k: stage_cpu[k] for k in ("render", "substeps", "events", "noise_sort", "pose")})
    parts["other"] = max(0.0, cpu - sum(parts.values()))
    ev = read_recording(path).events
    path.unlink()
    return {
        "wall": wall / seconds,
        "cpu": cpu / seconds,
        "share": {k: v / max(cpu, 1e-9) for k, v in parts.items()},
        "renders": cam["renders"] / seconds,
        "samples": cam["substep_samples"] / seconds,
        "events": ev,
    }


def identical(a, b) -> bool:
    return len(a) == len(b) and all(np.array_equal(getattr(a, k), getattr(b, k)) for k in "xytp")


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--quick", action="store_true", help="arena, half resolution, 2 s, 1 repeat")
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--resolutions", nargs="+", default=["half"], choices=("full", "half", "quarter"))
    parser.add_argument("--scenes", nargs="+", default=["arena", "office", "outdoor", "poster"])
    args = parser.parse_args()
    if args.quick:
        args.seconds, args.repeats, args.scenes, args.resolutions = 2.0, 1, ["arena"], ["half"]
    import numba

    from spiking_attitude.sim import reference
    from spiking_attitude.sim.event_camera import EventCameraSimulator
    from spiking_attitude.sim.simulate import simulate_sequence

    codes = {"current": EventCameraSimulator, "reference": reference.EventCameraSimulator}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for resolution in args.resolutions:  # warm-up: compile or load the cached kernels
            for cls in codes.values():
                simulate_sequence(
                    "office", 0.05, 0, resolution, out / "w.h5", progress=False, camera_simulator=cls
                )
        print(f"camera simulator, {args.seconds:g} s of flight per run, seed {args.seed}, "
              f"numba threads {numba.get_num_threads()}")  # fmt: skip
        print(f"cores: {os.cpu_count()}, load average before: {os.getloadavg()[0]:.1f}")
        head = (
            f"{'scene':8} {'res':7} {'wall/s':>6} {'cpu/s':>6} {'ref w/s':>7} {'ref c/s':>7} {'x cpu':>5} "
            f"{'x wall':>6} | " + " ".join(f"{k[:6]:>6}" for k in STAGES)
            + f" | {'rend/s':>6} {'smp/s':>6} {'Mev/s':>5} same load"
        )  # fmt: skip
        print(head)
        for resolution in args.resolutions:
            for scene in args.scenes:
                for repeat in range(args.repeats):
                    order = list(codes) if repeat % 2 == 0 else list(codes)[::-1]
                    r = {
                        name: run_case(scene, args.seconds, args.seed, resolution, out / "s.h5", codes[name])
                        for name in order
                    }
                    cur, ref = r["current"], r["reference"]
                    print(
                        f"{scene:8} {resolution:7} {cur['wall']:6.2f} {cur['cpu']:6.2f} "
                        f"{ref['wall']:7.2f} {ref['cpu']:7.2f} {ref['cpu'] / cur['cpu']:5.2f} "
                        f"{ref['wall'] / cur['wall']:6.2f} | "
                        + " ".join(f"{cur['share'][k]:6.1%}" for k in STAGES)
                        + f" | {cur['renders']:6.0f} {cur['samples'] / 1e3:5.0f}k "
                        f"{len(cur['events']) / args.seconds / 1e6:5.2f} "
                        f"{'yes' if identical(cur['events'], ref['events']) else 'no':>4} "
                        f"{os.getloadavg()[0]:4.1f}",
                        flush=True,
                    )  # fmt: skip


if __name__ == "__main__":
    main()
