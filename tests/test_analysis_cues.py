"""Cue probes: the ON/OFF-arrangement features see the direction of a rotation in simulated events,
change sign when the polarities are swapped, and the ridge probe recovers a linear relation."""

import numpy as np
import pytest

from spiking_attitude.analysis.cues import (
    causal_mean,
    density_features,
    polarity_motion_features,
    ridge_probe,
)
from spiking_attitude.errors import InputError
from spiking_attitude.events import concatenate, to_frames
from spiking_attitude.geometry import rotmat_from_euler
from spiking_attitude.sim.camera import CameraModel
from spiking_attitude.sim.event_camera import EventCameraSimulator
from spiking_attitude.sim.scenes import build_scene

WINDOW_US = 5000


def rotating_frames(rate_dps: float, axis: int, duration_us: int = 40_000) -> np.ndarray:
    """5 ms count frames of the real event simulator over the arena, rotating at a constant rate."""
    cam = CameraModel(subsample=4)
    sim = EventCameraSimulator(build_scene("arena", 0), cam, seed=0)

    def pose_at(t_us):
        t = np.atleast_1d(np.asarray(t_us, dtype=np.float64))
        angles = np.zeros((len(t), 3))
        angles[:, axis] = np.radians(rate_dps) * t * 1e-6
        return rotmat_from_euler(angles), np.tile([0.5, -1.0, -1.5], (len(t), 1))

    ev = concatenate(list(sim.run(pose_at, duration_us)))
    return to_frames(ev, WINDOW_US)[2:]  # skip the first frames (initial state)


@pytest.mark.parametrize("axis", [0, 1])
def test_polarity_motion_features_follow_the_direction_of_rotation(axis):
    """Roll and pitch at +-80 deg/s: the pooled features point opposite ways (cosine below -0.5),
    while their size is similar; a swap of ON and OFF negates them exactly."""
    plus = polarity_motion_features(rotating_frames(80.0, axis)).mean(axis=0)
    minus = polarity_motion_features(rotating_frames(-80.0, axis)).mean(axis=0)
    cosine = plus @ minus / (np.linalg.norm(plus) * np.linalg.norm(minus))
    assert cosine < -0.5, cosine
    assert 0.5 < np.linalg.norm(plus) / np.linalg.norm(minus) < 2.0


def test_swapping_polarities_negates_motion_features_and_permutes_density():
    rng = np.random.default_rng(0)
    frames = rng.poisson(0.3, size=(6, 2, 24, 32)).astype(np.float32)
    swapped = frames[:, ::-1]
    np.testing.assert_allclose(polarity_motion_features(swapped), -polarity_motion_features(frames))
    d, ds = density_features(frames, (3, 4)), density_features(swapped, (3, 4))
    np.testing.assert_allclose(ds[:, :12], d[:, 12:24])
    np.testing.assert_allclose(ds[:, -1], d[:, -1])
    with pytest.raises(InputError, match="frames"):
        polarity_motion_features(frames[:, :1])


def test_causal_mean_uses_only_the_past():
    x = np.arange(10, dtype=float)[:, None]
    out = causal_mean(x, 3)
    np.testing.assert_allclose(out[:, 0], [0, 0.5, 1, 2, 3, 4, 5, 6, 7, 8])


def test_ridge_probe_recovers_a_linear_map_and_scores_the_mean_label():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(400, 5))
    y = x @ rng.normal(size=(5, 2)) + 3.0 + 0.01 * rng.normal(size=(400, 2))
    result = ridge_probe(x[:300], y[:300], x[300:], y[300:], penalty=1e-3)
    assert np.all(result.ratio < 0.05) and np.all(result.correlation > 0.99)
    np.testing.assert_allclose(result.reference_rmse, np.sqrt(((y[:300].mean(0) - y[300:]) ** 2).mean(0)))
