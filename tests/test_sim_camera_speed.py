"""The sped-up event camera (issue 17) against the frozen code before it (``spiking_attitude.sim.reference``):
identical events scene by scene and at every resolution, and the same labels.

The stated tolerance is zero: on a stretch of real flight the two codes give the same events, every
pixel, polarity and microsecond. The speed-up changed how the work is organised (the sub-step
refinement per tile group in one kernel, the flow bound compiled), not what is computed.
(``tests/test_sim_camera_events.py`` keeps checking the current code against a densely rendered
reference.)
"""

import h5py
import numpy as np
import pytest

from spiking_attitude.events import concatenate
from spiking_attitude.sim import reference
from spiking_attitude.sim.camera import CameraModel
from spiking_attitude.sim.event_camera import EventCameraSimulator
from spiking_attitude.sim.flight import simulate_flight
from spiking_attitude.sim.scenes import build_scene
from spiking_attitude.sim.simulate import simulate_sequence

START_S = 4.0  # the first seconds of a flight are a calm take-off; this stretch turns and translates


def events_of(cls, scene, resolution, flight, duration_us):
    offset = START_S * 1e6
    sim = cls(scene, CameraModel.at_resolution(resolution), seed=5, camera_seed=1)
    return concatenate(list(sim.run(lambda t: flight.pose_at(np.asarray(t) + offset), duration_us))), sim


@pytest.mark.parametrize(
    ("scene_name", "resolution", "duration_us"),
    [("arena", "half", 150_000), ("arena", "quarter", 300_000), ("office", "quarter", 200_000),
     ("outdoor", "quarter", 200_000), ("poster", "quarter", 200_000)],
)  # fmt: skip
def test_events_equal_the_code_before_the_speed_up(scene_name, resolution, duration_us):
    scene = build_scene(scene_name)
    flight = simulate_flight(START_S + duration_us * 1e-6 + 0.01, 5, scene.envelope)
    new, sim = events_of(EventCameraSimulator, scene, resolution, flight, duration_us)
    old, _ = events_of(reference.EventCameraSimulator, scene, resolution, flight, duration_us)
    assert len(new) > 2_000 and sim.stats.substep_pixels > 0  # a stretch with motion and sub-steps
    assert len(new) == len(old)
    for field in "xytp":
        np.testing.assert_array_equal(getattr(new, field), getattr(old, field), err_msg=field)


def test_labels_and_state_are_bit_for_bit_the_same(tmp_path):
    """The flight is not touched by the speed-up: every state stream of the file is the same."""
    paths = [
        simulate_sequence(
            "poster", 0.3, 2, "quarter", tmp_path / f"{i}.h5", progress=False, camera_simulator=cls
        )
        for i, cls in enumerate((EventCameraSimulator, reference.EventCameraSimulator))
    ]
    with h5py.File(paths[0]) as a, h5py.File(paths[1]) as b:
        names = []
        a["state"].visit(lambda n: names.append(n) if isinstance(a["state"][n], h5py.Dataset) else None)
        assert {"fc/attitude", "fc/rate", "gt/attitude", "gt/rate", "t"} <= set(names)
        for name in names:
            np.testing.assert_array_equal(a["state"][name][()], b["state"][name][()], err_msg=name)
        for name in ("x", "y", "t", "p"):
            np.testing.assert_array_equal(a["events"][name][()], b["events"][name][()], err_msg=name)


def test_substeps_over_threads_equal_one_thread():
    """The parallel sub-step kernel (picked when numba has several threads) gives the same events as
    the one-thread kernel a run uses by default; here it runs on however many threads numba has."""
    scene = build_scene("arena")
    flight = simulate_flight(START_S + 0.11, 5, scene.envelope)
    offset = START_S * 1e6
    runs = []
    for parallel in (False, True):
        sim = EventCameraSimulator(scene, CameraModel.at_resolution("quarter"), seed=5, camera_seed=1)
        sim.renderer.parallel_substeps = parallel
        runs.append(concatenate(list(sim.run(lambda t: flight.pose_at(np.asarray(t) + offset), 100_000))))
        assert sim.stats.substep_samples > 0
    assert len(runs[0]) == len(runs[1]) > 1_000
    for field in "xytp":
        np.testing.assert_array_equal(getattr(runs[0], field), getattr(runs[1], field), err_msg=field)
