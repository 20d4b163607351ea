"""What a fresh clone's first run compiles (issue 17, item 3): one specialisation per kernel, the
hand-written cross product equal to numba's ``np.cross`` bit for bit, and no parallel kernel
compiled by a one-thread run. The cold compile time itself is measured, not tested
(docs/simulator_performance.md)."""

import numpy as np
from numba import njit

from spiking_attitude.sim import render
from spiking_attitude.sim.camera import CameraModel
from spiking_attitude.sim.event_camera import EventCameraSimulator
from spiking_attitude.sim.flight import simulate_flight
from spiking_attitude.sim.rotations_jit import cross3
from spiking_attitude.sim.scenes import build_scene


@njit
def _numba_cross(a, b):
    return np.cross(a, b)


def test_cross3_equals_np_cross_bit_for_bit():
    """The flight's labels stay bit for bit the same when np.cross is replaced by cross3."""
    rng = np.random.default_rng(0)
    for _ in range(200):
        a, b = rng.normal(size=3) * 10.0 ** rng.integers(-6, 6), rng.normal(size=3)
        expected = _numba_cross(a, b)
        assert cross3(a, b).tobytes() == expected.tobytes()
        assert np.cross(a, b).tobytes() == expected.tobytes()


def test_a_one_thread_camera_run_compiles_one_specialisation_of_each_render_kernel():
    """Each render kernel is compiled for one signature (a count typed Literal[int](0) once compiled
    the batch function three times), and the parallel sub-step kernel is not compiled at all."""
    import numba

    before = len(render.substep_kernel_parallel.signatures)
    scene = build_scene("arena")
    flight = simulate_flight(4.06, 5, scene.envelope)
    sim = EventCameraSimulator(scene, CameraModel.at_resolution("quarter"), seed=5, camera_seed=1)
    threads = numba.get_num_threads()
    numba.set_num_threads(1)  # as `simulate --threads 1` and every simulate-dataset worker of one thread
    try:
        list(sim.run(lambda t: flight.pose_at(np.asarray(t) + 4e6), 50_000))
    finally:
        numba.set_num_threads(threads)
    assert sim.stats.substep_samples > 0
    for kernel in (render.render_kernel, render.substep_kernel):
        assert len(kernel.signatures) == 1, kernel.py_func.__name__
    # Functions called only from compiled kernels show no signature when the kernels came from the
    # cache (their code is linked into the cached kernel), and one when compiled here; where another
    # test of this process ran the parallel sub-step kernel, that kernel compiled its own (a second).
    parallel_compiled = len(render.substep_kernel_parallel.signatures) > 0
    for kernel in (render._render_pixels, render._substep_group):
        assert len(kernel.signatures) <= (2 if parallel_compiled else 1), kernel.py_func.__name__
    assert len(render.substep_kernel_parallel.signatures) == before
