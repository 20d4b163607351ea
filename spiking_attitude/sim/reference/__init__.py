"""A frozen copy of the event-camera simulator as it was before the speed-up of issue 17 (simulator
version 1: ``render``, ``event_camera``, ``substeps``), kept unchanged as the baseline.

Design choices:
- Kept as code, not as stored outputs: ``benchmarks/bench_sim.py`` times the current simulator against
  this one on the same flights in the same run (on a shared machine only a same-run ratio means
  anything), and ``tests/test_sim_camera_speed.py`` compares their events scene by scene.
- Only what the speed-up changed is copied; both use the same scenes, camera model, pose table,
  flight and event model (``sim.dvs``), which it did not change. Copy ``sim/dvs.py`` here before
  changing it. Nothing outside the benchmark and the tests imports this package, so its
  kernels are compiled only there.
- Do not edit: a change here changes what "the current code" of the issue's ratio means.
"""

from spiking_attitude.sim.reference.event_camera import EventCameraSimulator

__all__ = ["EventCameraSimulator"]
