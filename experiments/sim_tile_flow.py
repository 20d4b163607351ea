"""How much faster the fastest image tile moves than the mean tile along a simulated flight: the most
that rendering each tile at its own rate could save over one whole-image render rate (issue 17).

    python experiments/sim_tile_flow.py arena half 6     # scene, resolution, seconds (flight seed 5)

Design choices:
- **The bound's own numbers**: the camera's whole-render step bound is the maximum over tiles of a
  per-tile image speed. This script wraps ``EventCameraSimulator.flow_px_per_us``, recomputes the
  per-tile terms with numpy at every evaluation, checks that their maximum is the compiled bound's
  value, and reports max / mean over tiles (per evaluation and summed), so nothing about the bound
  is modelled anew.
- **Nothing written**: the sequence goes to a temporary folder and is deleted.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path
from unittest import mock

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from spiking_attitude.sim import event_camera
from spiking_attitude.sim.simulate import simulate_sequence


def record_tile_flows(records: list[np.ndarray]):
    """A replacement for ``flow_px_per_us`` that appends each evaluation's per-tile speeds to ``records``."""
    compiled = event_camera.EventCameraSimulator.flow_px_per_us

    def per_tile(self, omega_body, v_world, r_wb, tile_depth):
        mount = self.camera.mount
        w = mount @ np.asarray(omega_body, float)
        v = mount @ (np.asarray(r_wb).T @ np.asarray(v_world, float))
        axes, radius = self._tile_axis, self._tile_radius
        rotation = np.linalg.norm(np.cross(w, axes), axis=1) + np.linalg.norm(w) * radius
        translation = (np.linalg.norm(np.cross(v, axes), axis=1) + np.linalg.norm(v) * radius) / np.maximum(
            tile_depth, 0.05
        )
        flows = self.camera.focal_sensor_px * self._tile_gain * (rotation + translation)
        bound = compiled(self, omega_body, v_world, r_wb, tile_depth)
        if abs(flows.max() - bound) > 1e-6 * max(bound, 1e-12):
            raise AssertionError(f"per-tile maximum {flows.max()} differs from the compiled bound {bound}")
        records.append(flows)
        return bound

    return per_tile


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene")
    parser.add_argument("resolution", choices=("full", "half", "quarter"))
    parser.add_argument("seconds", type=float)
    parser.add_argument("--seed", type=int, default=5, help="flight seed")
    args = parser.parse_args(argv)
    records: list[np.ndarray] = []
    recording = record_tile_flows(records)
    with (
        mock.patch.object(event_camera.EventCameraSimulator, "flow_px_per_us", recording),
        tempfile.TemporaryDirectory() as folder,
    ):
        simulate_sequence(
            args.scene,
            args.seconds,
            seed=args.seed,
            resolution=args.resolution,
            out=Path(folder) / "sequence.h5",
            progress=False,
        )
    flows = np.array(records)
    print(
        f"{args.scene} {args.resolution} {args.seconds:g} s: {flows.shape[1]} tiles, {len(flows)} evaluations"
    )
    print(f"fastest over mean tile, mean over evaluations: {np.mean(flows.max(1) / flows.mean(1)):.2f}")
    print(f"fastest over mean tile, summed: {flows.max(1).sum() / flows.mean(1).sum():.2f}")
    print(f"median over fastest tile: {np.mean(np.median(flows, 1) / flows.max(1)):.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
