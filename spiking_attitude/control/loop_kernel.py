"""The closed loop's tick kernel: the simulator's flight-controller loop with the network's estimate in.

``fly_ticks`` runs control ticks ``k0 .. k1 - 1`` of a hover (position hold): IMU sample and external
sensor from the true state, the flight controller's estimator (still run: yaw, yaw rate r, velocity and
position come from it and from the external sensor, as on the paper's drone), the cascaded controller,
then the rigid body over the tick. The state after tick ``k`` is logged at ``k + 1``, so the pose at
``t_k`` is known after ticks ``0 .. k - 1`` only: the camera can be given poses up to a time without
the controller having had to act at that time.

Design choices:
- It is built from the simulator's own compiled parts (``sense_and_estimate``: the IMU, external
  sensor and estimator tick that ``sim.flight`` flies with; ``control_kernel``; ``rk4_step``): one
  implementation of sensors, estimator, control law and dynamics. The orchestration differs from
  ``sim.flight._run_segment`` in three ways only: no pilot
  segments (one position setpoint), a network estimate can replace roll, pitch, p and q, and
  on the network the controller runs when an estimate *arrives* (``control_now`` at ``k0``, ``dt``
  the time since its last run) with the motor command held in between, as PX4's rate controller runs
  on each new angular-velocity message.
- Divergence is checked every tick (tilt, distance from the hold point, non-finite state) and ends
  the call early with a code, so a flight that diverges stops cleanly at the tick it did.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from spiking_attitude.sim.control import control_kernel
from spiking_attitude.sim.onboard import hover_motor_speed, sense_and_estimate
from spiking_attitude.sim.quadrotor import rk4_step
from spiking_attitude.sim.rotations_jit import euler_from_quat

DIVERGED_NONE = 0
DIVERGED_TILT = 1
DIVERGED_DISTANCE = 2
DIVERGED_NONFINITE = 3
DIVERGENCE_REASONS = {
    DIVERGED_TILT: "tilt above the limit",
    DIVERGED_DISTANCE: "too far from the hold point",
    DIVERGED_NONFINITE: "non-finite state",
}


@njit(cache=True)
def fly_ticks(
    k0,
    k1,
    x,
    cs,
    es,
    phases,
    ext,
    held,
    mode,
    sp,
    use_network,
    control_now,
    network,
    dt_control,
    qp,
    gk,
    ek,
    dt,
    substeps,
    ext_every,
    wind,
    gyro_white,
    accel_white,
    gyro_bias,
    accel_bias,
    vib_dirs,
    vib_acc,
    vib_gyro,
    gyro_range,
    accel_range,
    ext_vel_noise,
    ext_pos_noise,
    ext_hdg_noise,
    hold,
    max_tilt,
    max_distance,
    log_pos,
    log_vel,
    log_quat,
    log_rate,
    log_fc_att,
    log_fc_rate,
    log_used,
):  # pragma: no cover - compiled
    """Ticks ``k0 .. k1 - 1``; returns ``(next tick, divergence code)``. Carried arrays change in place."""
    zero3 = np.zeros(3)
    hover_speed = hover_motor_speed(qp)
    h = dt / substeps
    est = np.empty(12)
    for k in range(k0, k1):
        _, _, fc_att, fc_rate = sense_and_estimate(
            k,
            x,
            es,
            phases,
            ext,
            qp,
            ek,
            dt,
            ext_every,
            hover_speed,
            wind[k],
            gyro_white,
            accel_white,
            gyro_bias,
            accel_bias,
            vib_dirs,
            vib_acc,
            vib_gyro,
            gyro_range,
            accel_range,
            ext_vel_noise,
            ext_pos_noise,
            ext_hdg_noise,
        )
        log_fc_att[k] = fc_att
        log_fc_rate[k] = fc_rate
        est[0:3] = fc_att
        est[3:6] = fc_rate
        est[6:9] = ext[0:3]
        est[9:12] = ext[3:6]
        if use_network:
            est[0] = network[0]
            est[1] = network[1]
            est[3] = network[2]
            est[4] = network[3]
            if k == k0 and control_now:
                commands, cs_new, _, _, _, _ = control_kernel(mode, sp, est, cs, gk, qp, dt_control)
                cs[:] = cs_new
                held[:] = commands
        else:
            commands, cs_new, _, _, _, _ = control_kernel(mode, sp, est, cs, gk, qp, dt)
            cs[:] = cs_new
            held[:] = commands
        log_used[k, 0] = est[0]
        log_used[k, 1] = est[1]
        log_used[k, 2] = est[3]
        log_used[k, 3] = est[4]
        for _ in range(substeps):
            x[:] = rk4_step(qp, x, held, h, wind[k], zero3)
        for i in range(4):
            phases[i] = (phases[i] + x[13 + i] * dt) % (2.0 * math.pi)
        log_pos[k + 1] = x[0:3]
        log_vel[k + 1] = x[3:6]
        log_quat[k + 1] = x[6:10]
        log_rate[k + 1] = x[10:13]
        finite = True
        for i in range(17):
            if not np.isfinite(x[i]):
                finite = False
        if not finite:
            return k + 1, DIVERGED_NONFINITE
        att = euler_from_quat(x[6:10])
        if abs(att[0]) > max_tilt or abs(att[1]) > max_tilt:
            return k + 1, DIVERGED_TILT
        d = math.sqrt((x[0] - hold[0]) ** 2 + (x[1] - hold[1]) ** 2 + (x[2] - hold[2]) ** 2)
        if d > max_distance:
            return k + 1, DIVERGED_DISTANCE
    return k1, DIVERGED_NONE
