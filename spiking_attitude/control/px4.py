"""Estimates as the fields a PX4 flight controller takes from a companion computer (ROS 2, ``px4_msgs``).

Pure functions over numbers and dicts (no ROS 2 needed): each returns a dict whose keys are the
``px4_msgs`` field names, ready to copy into the message on the companion computer (docs/px4.md).

Conventions (PX4's and ours agree; this module states and tests it):
- Body frame **FRD** (x forward, y right, z down), world frame **NED** (x north, y east, z down). Roll is
  positive right side down, pitch positive nose up, yaw positive clockwise seen from above (north ->
  east): the simulator's and the labels' convention (DESIGN.md section 3).
- Quaternions are Hamilton ``(w, x, y, z)`` rotating FRD body vectors into NED (``v_ned = q v_frd
  q*``), as ``VehicleAttitude.q`` and ``VehicleOdometry.q``; ZYX Euler angles: ``q = q_z(yaw) q_y(pitch)
  q_x(roll)``. The network gives roll and pitch; yaw comes from the flight controller (its heading, the
  ``yaw`` argument), so the quaternion says nothing new about yaw.
- Body rates ``(p, q, r)`` [rad/s] in FRD, as ``VehicleAngularVelocity.xyz`` and
  ``VehicleOdometry.angular_velocity``; the network gives p and q, r comes from the gyro.
- Timestamps are integer microseconds on PX4's clock (``hrt_absolute_time``, since boot). An estimate
  describes its frame's interval, so ``timestamp_sample`` is the frame's end time mapped to PX4's clock
  (``companion_us + offset_us``; the offset comes from the uXRCE-DDS time synchronisation or
  ``TimesyncStatus``), and ``timestamp`` the publication time. PX4 rejects samples from its future.
- ROS 2 itself (REP 103) uses ENU / FLU; :func:`ned_frd_from_enu_flu` converts a ROS pose to PX4's.
- Units: radians, rad/s, metres; unknown fields are NaN, as PX4 expects (``VehicleOdometry``: a NaN
  position means "no position", and EKF2 fuses only the valid parts).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from spiking_attitude.errors import InputError

POSE_FRAME_NED = 1  # px4_msgs/VehicleOdometry POSE_FRAME_NED
VELOCITY_FRAME_NED = 1  # VELOCITY_FRAME_NED
VELOCITY_FRAME_BODY_FRD = 3  # VELOCITY_FRAME_BODY_FRD
UINT64_MAX = 2**64 - 1

# Rotation between ENU and NED (its own inverse): x_ned = y_enu, y_ned = x_enu, z_ned = -z_enu.
_NED_FROM_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
# FLU body (ROS) to FRD body (PX4): x same, y and z flipped.
_FRD_FROM_FLU = np.diag([1.0, -1.0, -1.0])


def quaternion_from_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Hamilton ``(w, x, y, z)`` of ZYX Euler angles: FRD body -> NED."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    q = np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )
    return q if q[0] >= 0 else -q  # PX4 keeps w >= 0 in the messages it publishes; either sign is valid


def rotation_from_quaternion(q: np.ndarray) -> np.ndarray:
    w, x, y, z = (float(v) for v in np.asarray(q, dtype=np.float64) / np.linalg.norm(q))
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quaternion_from_rotation(r: np.ndarray) -> np.ndarray:
    """Hamilton ``(w, x, y, z)`` with ``w >= 0`` of a rotation matrix."""
    r = np.asarray(r, dtype=np.float64)
    t = np.trace(r)
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2
        q = [(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
    elif r[1, 1] > r[2, 2]:
        s = math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2
        q = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s]
    else:
        s = math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2
        q = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def euler_from_quaternion(q: np.ndarray) -> tuple[float, float, float]:
    """ZYX roll, pitch, yaw [rad] of an FRD -> NED quaternion."""
    r = rotation_from_quaternion(q)
    return (
        math.atan2(r[2, 1], r[2, 2]),
        math.asin(max(-1.0, min(1.0, -r[2, 0]))),
        math.atan2(r[1, 0], r[0, 0]),
    )


def ned_frd_from_enu_flu(q_enu_flu: np.ndarray) -> np.ndarray:
    """A ROS pose quaternion (FLU body -> ENU world) as PX4's (FRD body -> NED world)."""
    r = _NED_FROM_ENU @ rotation_from_quaternion(q_enu_flu) @ _FRD_FROM_FLU.T
    return quaternion_from_rotation(r)


def enu_flu_from_ned_frd(q_ned_frd: np.ndarray) -> np.ndarray:
    """The inverse of :func:`ned_frd_from_enu_flu`."""
    r = _NED_FROM_ENU.T @ rotation_from_quaternion(q_ned_frd) @ _FRD_FROM_FLU
    return quaternion_from_rotation(r)


def frd_from_flu(v: np.ndarray) -> np.ndarray:
    """A body vector (rates, velocity) from ROS's FLU to PX4's FRD."""
    return _FRD_FROM_FLU @ np.asarray(v, dtype=np.float64)


def px4_timestamp(companion_us: int, offset_us: int, source: str = "timestamp") -> int:
    """A companion-computer time [us] on PX4's clock (``companion_us + offset_us``), checked to be a
    valid ``uint64`` microsecond count."""
    if isinstance(companion_us, float) or isinstance(offset_us, float):
        raise InputError(None, source, "integer microseconds (no floating-point time stamps)")
    t = int(companion_us) + int(offset_us)
    if not 0 < t <= UINT64_MAX:
        raise InputError(None, source, "a time after PX4's boot (positive, uint64 microseconds)", str(t))
    return t


def _check_finite(values, name: str) -> np.ndarray:
    a = np.asarray(values, dtype=np.float64).reshape(-1)
    if not np.all(np.isfinite(a)):
        raise InputError(None, name, "finite values", str(a.tolist()))
    return a


def vehicle_attitude(
    roll: float, pitch: float, yaw: float, t_sample_us: int, t_now_us: int, offset_us: int = 0
) -> dict[str, Any]:
    """``px4_msgs/VehicleAttitude`` fields from the network's roll and pitch and the FC's yaw."""
    _check_finite([roll, pitch, yaw], "attitude")
    return {
        "timestamp": px4_timestamp(t_now_us, offset_us),
        "timestamp_sample": px4_timestamp(t_sample_us, offset_us, "timestamp_sample"),
        "q": quaternion_from_euler(roll, pitch, yaw).astype(np.float32).tolist(),
        "delta_q_reset": [1.0, 0.0, 0.0, 0.0],
        "quat_reset_counter": 0,
    }


def vehicle_angular_velocity(
    p: float, q: float, r: float, t_sample_us: int, t_now_us: int, offset_us: int = 0
) -> dict[str, Any]:
    """``px4_msgs/VehicleAngularVelocity`` fields: FRD body rates [rad/s] (p, q from the network, r
    from the gyro); ``xyz_derivative`` is unknown (NaN)."""
    _check_finite([p, q, r], "body rates")
    return {
        "timestamp": px4_timestamp(t_now_us, offset_us),
        "timestamp_sample": px4_timestamp(t_sample_us, offset_us, "timestamp_sample"),
        "xyz": [float(p), float(q), float(r)],
        "xyz_derivative": [math.nan] * 3,
    }


def vehicle_odometry(
    roll: float,
    pitch: float,
    yaw: float,
    rates_frd: tuple[float, float, float],
    t_sample_us: int,
    t_now_us: int,
    offset_us: int = 0,
    orientation_std_rad: float = math.radians(3.0),
    reset_counter: int = 0,
) -> dict[str, Any]:
    """``px4_msgs/VehicleOdometry`` fields for ``/fmu/in/vehicle_visual_odometry`` (EKF2 external
    vision): orientation and body rates only; position and velocity NaN (not measured). The default
    orientation standard deviation is the paper's +-3 deg."""
    _check_finite([roll, pitch, yaw, *rates_frd], "odometry")
    var = float(orientation_std_rad) ** 2
    nan3 = [math.nan] * 3
    return {
        "timestamp": px4_timestamp(t_now_us, offset_us),
        "timestamp_sample": px4_timestamp(t_sample_us, offset_us, "timestamp_sample"),
        "pose_frame": POSE_FRAME_NED,
        "position": nan3,
        "q": quaternion_from_euler(roll, pitch, yaw).astype(np.float32).tolist(),
        "velocity_frame": VELOCITY_FRAME_BODY_FRD,
        "velocity": nan3,
        "angular_velocity": [float(v) for v in rates_frd],
        "position_variance": nan3,
        "orientation_variance": [var, var, var],
        "velocity_variance": nan3,
        "reset_counter": int(reset_counter),
        "quality": 0,
    }


def messages_for_estimate(
    estimate: np.ndarray, yaw: float, r: float, t_frame_end_us: int, t_now_us: int, offset_us: int = 0
) -> dict[str, dict[str, Any]]:
    """All three messages for one network estimate ``(roll, pitch, p, q)`` [rad, rad/s]."""
    roll, pitch, p, q = (float(v) for v in np.asarray(estimate).reshape(4))
    return {
        "vehicle_attitude": vehicle_attitude(roll, pitch, yaw, t_frame_end_us, t_now_us, offset_us),
        "vehicle_angular_velocity": vehicle_angular_velocity(p, q, r, t_frame_end_us, t_now_us, offset_us),
        "vehicle_odometry": vehicle_odometry(
            roll, pitch, yaw, (p, q, r), t_frame_end_us, t_now_us, offset_us
        ),
    }
