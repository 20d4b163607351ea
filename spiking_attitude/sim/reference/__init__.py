"""A frozen copy of the event-camera simulator as it was before the speed-up of issue 17 (simulator
version 1: ``render``, ``event_camera``, ``dvs``, ``substeps``), kept unchanged as the baseline.

Design choices:
- Kept as code, not as stored outputs: ``benchmarks/bench_sim.py`` times the current simulator against
  this one on the same flights in the same run (on a shared machine only a same-run ratio means
  anything), and ``tests/test_sim_camera_speed.py`` compares their events scene by scene.
- Only the camera half is copied; both use the same scenes, camera model, pose table and flight, which
  the speed-up did not change. Nothing outside the benchmark and the tests imports this package, so its
  kernels are compiled only there.
- Do not edit: a change here changes what "the current code" of the issue's ratio means.
"""

from spiking_attitude.sim.reference.event_camera import EventCameraSimulator

__all__ = ["EventCameraSimulator"]
