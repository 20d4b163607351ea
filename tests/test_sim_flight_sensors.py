"""IMU, flight-controller estimator and the labels of a simulated flight, checked against the trajectory."""

import math

import numpy as np
import pytest

from spiking_attitude import geometry as g
from spiking_attitude.sim import (
    ComplementaryFilter,
    FlightConfig,
    FlightEnvelope,
    ImuParams,
    PilotProfile,
    WindConfig,
    simulate_flight,
)
from spiking_attitude.sim.quadrotor import GRAVITY
from spiking_attitude.sim.wind import wind_series

STILL = PilotProfile("still", {"hover": 1.0})


@pytest.fixture(scope="module")
def aggressive():
    return simulate_flight(40.0, 7, FlightEnvelope(profile="aggressive"))


@pytest.fixture(scope="module")
def hover_log():
    """A quiet hover with the rotor vibration switched off, to look at the IMU's own errors."""
    config = FlightConfig(imu=ImuParams(vibration_accel=0.0, vibration_gyro=0.0))
    return simulate_flight(20.0, 3, FlightEnvelope(profile=STILL, wind_scale=0.0), config)


def test_true_rates_agree_with_the_derivative_of_the_true_attitude(aggressive):
    """Euler kinematics: d/dt (roll, pitch, yaw) = W(roll, pitch) (p, q, r) on the stored gt streams."""
    streams = aggressive.streams()
    att = streams["gt/attitude"].values.astype(np.float64)
    att[:, 2] = np.unwrap(att[:, 2])
    rate = streams["gt/rate"].values.astype(np.float64)
    t = streams["gt/attitude"].t * 1e-6
    euler_dot = (att[2:] - att[:-2]) / (t[2:] - t[:-2])[:, None]
    predicted = np.einsum("nij,nj->ni", g.euler_rate_matrix(att[1:-1]), rate[1:-1])
    assert np.abs(rate).max() > 3.0  # an aggressive flight, not a trivial one
    # float32 storage (1e-7 rad over 2 ms: 1e-4 rad/s) plus the central difference's O(dt^2) error
    np.testing.assert_allclose(euler_dot, predicted, atol=3e-3)
    assert np.sqrt(np.mean((euler_dot - predicted) ** 2)) < 5e-4


def test_accelerometer_reads_the_specific_force_of_the_trajectory(aggressive):
    """acc ~ R^T (dv/dt - g) from the logged velocity, up to noise, bias and rotor vibration."""
    dt = 1e-3
    acc_world = np.gradient(aggressive.velocity, dt, axis=0)
    r_wb = g.quat_to_rotmat(aggressive.quaternion)
    expected = np.einsum("nji,nj->ni", r_wb, acc_world - np.array([0.0, 0.0, GRAVITY]))
    err = aggressive.imu_acc - expected
    # vibration (2 m/s^2 per rotor at hover, in random directions) dominates: average it out
    kernel = np.ones(50) / 50
    smooth = np.column_stack([np.convolve(err[:, i], kernel, mode="valid") for i in range(3)])
    assert np.sqrt(np.mean(smooth**2)) < 0.3
    assert np.std(err) > 0.5  # the raw stream does carry the vibration


def test_gyro_noise_and_bias_have_the_mems_figures(hover_log):
    imu = ImuParams()
    err = hover_log.imu_gyro - hover_log.body_rate
    bias = err.mean(axis=0)
    white = err - bias
    sigma = imu.gyro_noise_density * math.sqrt(1000.0)
    np.testing.assert_allclose(white.std(axis=0), sigma, rtol=0.1)
    # white noise averages down with sqrt(N): 100-sample means shrink tenfold
    means = white[: white.shape[0] // 100 * 100].reshape(-1, 100, 3).mean(axis=1)
    np.testing.assert_allclose(means.std(axis=0), sigma / 10, rtol=0.25)
    # a constant bias of the stated size is present (not zero, not absurd)
    assert 1e-5 < np.abs(bias).max() < 5 * imu.gyro_bias_sigma
    acc_mean = hover_log.imu_acc.mean(axis=0)
    np.testing.assert_allclose(acc_mean, [0.0, 0.0, -GRAVITY], atol=0.25)


def test_estimator_error_is_small_biased_and_delayed_like_a_flight_controller(aggressive):
    err = np.degrees(aggressive.fc_attitude[:, :2] - aggressive.attitude[:, :2])
    rmse = np.sqrt(np.mean(err**2, axis=0))
    assert np.all((rmse > 0.05) & (rmse < 2.0)), rmse
    assert np.abs(err.mean(axis=0)).max() > 0.01  # a bias is present (accelerometer bias, gyro bias)
    # rates: bias-corrected gyro through the 40 Hz low-pass, about 5-6 ms behind the truth
    for axis in range(2):
        truth = aggressive.body_rate[:, axis]
        est = aggressive.fc_rate[:, axis]
        lags = np.arange(0, 15)
        corr = [np.corrcoef(truth[: truth.size - lag], est[lag:])[0, 1] for lag in lags]
        assert 3 <= lags[int(np.argmax(corr))] <= 9
        rate_rmse = np.degrees(np.sqrt(np.mean((est - truth) ** 2)))
        assert 0.1 < rate_rmse < 10.0


def test_estimator_corrects_a_wrong_initial_tilt_and_learns_the_gyro_bias():
    """At rest: the accelerometer pulls a 5 deg error out (ATT_W_ACC = 0.2: ~5 s), and the bias integral
    converges to the true gyro offset."""
    cf = ComplementaryFilter(rate_hz=1000.0, attitude=(math.radians(5.0), 0.0, 0.0))
    gyro_bias = np.array([0.01, -0.02, 0.0])
    acc = np.array([0.0, 0.0, -GRAVITY])
    for _ in range(60000):
        out = cf.update(gyro_bias, acc, 1e-3, ext_heading=0.0)
    np.testing.assert_allclose(out.attitude, 0.0, atol=math.radians(0.05))
    np.testing.assert_allclose(out.gyro_bias, gyro_bias, atol=1e-3)
    np.testing.assert_allclose(out.body_rate, 0.0, atol=1e-3)


def test_without_acceleration_compensation_a_sustained_acceleration_tilts_the_estimate():
    """The classic complementary-filter error the labels must show when compensation is off: a
    constant sideways acceleration looks like tilt."""
    from spiking_attitude.sim import EstimatorParams

    cf = ComplementaryFilter(EstimatorParams(accel_compensation=False), rate_hz=1000.0)
    acc = np.array([0.0, 1.0, -GRAVITY])  # level, accelerating at 1 m/s^2 to the right (+y)
    apparent = -math.atan2(1.0, GRAVITY)  # the specific force points as if rolled left
    rolls = []
    for _ in range(50000):
        rolls.append(cf.update(np.zeros(3), acc, 1e-3).attitude[0])
    assert 0.5 * apparent > rolls[4999] > 1.5 * apparent  # most of it within 5 s (ATT_W_ACC = 0.2)
    assert rolls[-1] == pytest.approx(apparent, abs=math.radians(0.1))


def test_wind_series_is_seeded_scaled_and_has_the_stated_turbulence():
    config = WindConfig(gust_rate=0.0, turbulence_sigma=0.5)
    a = wind_series(config, 200000, 1e-3, np.random.default_rng(1))
    b = wind_series(config, 200000, 1e-3, np.random.default_rng(1))
    np.testing.assert_array_equal(a, b)
    assert a[:, 0].std() == pytest.approx(0.5, rel=0.25)
    assert not wind_series(config, 100, 1e-3, np.random.default_rng(1), scale=0.0).any()
    gusty = wind_series(
        WindConfig(gust_rate=1.0, turbulence_sigma=0.0), 20000, 1e-3, np.random.default_rng(2)
    )
    assert 0.3 < np.abs(gusty).max() < 5.0  # gusts of up to 2.5 m/s, sometimes overlapping


@pytest.mark.parametrize("b", [1.0, 0.001])
def test_first_order_recursion_is_scipys_lfilter_to_the_bit(b):
    """The wind's Gauss-Markov turbulence and the pilot's point-mass prediction use this loop in place
    of ``scipy.signal.lfilter`` (whose import cost seconds per simulation process): same floats."""
    from scipy.signal import lfilter

    from spiking_attitude.sim.filters import first_order_recursion

    rng = np.random.default_rng(0)
    x, before, a = rng.standard_normal((3000, 3)), rng.standard_normal(3), 0.9993
    expected, _ = lfilter([b], [1.0, -a], x, axis=0, zi=a * before[None, :])
    assert np.array_equal(first_order_recursion(x, a, b, before), expected)
    assert np.array_equal(first_order_recursion(x, a, b, np.zeros(3)), lfilter([b], [1.0, -a], x, axis=0))
