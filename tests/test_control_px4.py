"""The PX4 adapter: frames (NED/FRD vs ROS ENU/FLU), quaternions, body rates, timestamps. No ROS 2 here:
the functions return the px4_msgs field names and values, checked against the conventions directly."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spiking_attitude import geometry
from spiking_attitude.control import px4
from spiking_attitude.errors import InputError


def test_roll_right_side_down_and_pitch_nose_up_in_ned():
    # roll +30 deg: the right wing (body +y) points down (NED +z)
    r = px4.rotation_from_quaternion(px4.quaternion_from_euler(math.radians(30), 0, 0))
    assert (r @ [0, 1, 0])[2] == pytest.approx(math.sin(math.radians(30)))
    # pitch +20 deg: the nose (body +x) points up (NED -z)
    r = px4.rotation_from_quaternion(px4.quaternion_from_euler(0, math.radians(20), 0))
    assert (r @ [1, 0, 0])[2] == pytest.approx(-math.sin(math.radians(20)))
    # yaw +90 deg: the nose points east
    r = px4.rotation_from_quaternion(px4.quaternion_from_euler(0, 0, math.radians(90)))
    np.testing.assert_allclose(r @ [1, 0, 0], [0, 1, 0], atol=1e-12)


@pytest.mark.parametrize("angles", [(0.1, -0.2, 2.5), (-0.7, 0.4, -3.0), (0.0, 0.0, 0.0), (1.2, -1.3, 0.3)])
def test_quaternion_matches_the_package_geometry_and_round_trips(angles):
    q = px4.quaternion_from_euler(*angles)
    ours = geometry.quat_from_euler(np.array([angles]))[0]
    assert q[0] >= 0
    np.testing.assert_allclose(np.abs(np.dot(q, ours)), 1.0, atol=1e-12)  # same rotation (sign free)
    np.testing.assert_allclose(px4.euler_from_quaternion(q), angles, atol=1e-9)
    np.testing.assert_allclose(px4.quaternion_from_rotation(px4.rotation_from_quaternion(q)), q, atol=1e-12)


def test_ros_enu_flu_converts_to_ned_frd():
    # ROS: a level vehicle facing east (yaw 0 in ENU points east) is PX4 yaw +90 deg (east), level
    q_ned = px4.ned_frd_from_enu_flu(np.array([1.0, 0, 0, 0]))
    np.testing.assert_allclose(px4.euler_from_quaternion(q_ned), (0, 0, math.pi / 2), atol=1e-12)
    # ROS facing north (ENU yaw +90) is PX4 yaw 0
    q_enu = np.array([math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)])
    np.testing.assert_allclose(
        px4.euler_from_quaternion(px4.ned_frd_from_enu_flu(q_enu)), (0, 0, 0), atol=1e-12
    )
    for angles in [(0.2, -0.1, 1.0), (-0.5, 0.3, -2.0)]:
        q = px4.quaternion_from_euler(*angles)
        np.testing.assert_allclose(px4.ned_frd_from_enu_flu(px4.enu_flu_from_ned_frd(q)), q, atol=1e-12)
    # a roll rate to the right in FRD is negative about FLU x? no: x is shared; y and z flip
    np.testing.assert_allclose(px4.frd_from_flu([0.1, 0.2, 0.3]), [0.1, -0.2, -0.3])


def test_messages_carry_px4_fields_units_and_times():
    est = np.array([math.radians(5), math.radians(-3), 0.2, -0.1])
    msgs = px4.messages_for_estimate(
        est, yaw=1.0, r=0.05, t_frame_end_us=1_005_000, t_now_us=1_006_200, offset_us=500
    )
    att = msgs["vehicle_attitude"]
    assert att["timestamp"] == 1_006_700 and att["timestamp_sample"] == 1_005_500
    assert att["timestamp_sample"] <= att["timestamp"]
    np.testing.assert_allclose(
        px4.euler_from_quaternion(np.array(att["q"])), (est[0], est[1], 1.0), atol=1e-6
    )
    rates = msgs["vehicle_angular_velocity"]
    assert rates["xyz"] == [pytest.approx(0.2), pytest.approx(-0.1), pytest.approx(0.05)]
    assert all(math.isnan(v) for v in rates["xyz_derivative"])
    odo = msgs["vehicle_odometry"]
    assert odo["pose_frame"] == px4.POSE_FRAME_NED and all(math.isnan(v) for v in odo["position"])
    assert odo["angular_velocity"] == rates["xyz"]
    assert odo["orientation_variance"][0] == pytest.approx(math.radians(3) ** 2)
    assert set(att) == {"timestamp", "timestamp_sample", "q", "delta_q_reset", "quat_reset_counter"}


def test_bad_timestamps_and_values_are_errors():
    with pytest.raises(InputError, match="integer microseconds"):
        px4.px4_timestamp(1.5, 0)
    with pytest.raises(InputError, match="after PX4's boot"):
        px4.px4_timestamp(100, -200)
    with pytest.raises(InputError, match="finite"):
        px4.vehicle_attitude(math.nan, 0, 0, 1, 2)
