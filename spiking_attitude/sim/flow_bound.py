"""The whole-render step bound of the event camera, compiled: how fast the fastest image tile moves.

Design choice: the bound is evaluated two or three times per render step (prediction, check against the
poses flown, retries). As numpy on ``(tiles, 3)`` arrays it cost about 0.4 ms a call in array
overheads, 5-10 % of a sequence; here it is one loop over the tiles with the same arithmetic
(:meth:`spiking_attitude.sim.event_camera.EventCameraSimulator.flow_px_per_us` documents the bound).
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def flow_px_per_us(omega_body, v_world, r_wb, mount, tile_axis, tile_radius, tile_gain, tile_depth, focal):
    """``focal * max_tile gain * (|w x a| + |w| r + (|v x a| + |v| r) / max(d, 0.05))`` with ``w``, ``v``
    the camera-frame angular and linear velocity, ``a`` the tile's axis, ``r`` its angular radius, ``d``
    its nearest depth (sensor pixels per microsecond)."""
    vb0 = r_wb[0, 0] * v_world[0] + r_wb[1, 0] * v_world[1] + r_wb[2, 0] * v_world[2]
    vb1 = r_wb[0, 1] * v_world[0] + r_wb[1, 1] * v_world[1] + r_wb[2, 1] * v_world[2]
    vb2 = r_wb[0, 2] * v_world[0] + r_wb[1, 2] * v_world[1] + r_wb[2, 2] * v_world[2]
    w0 = mount[0, 0] * omega_body[0] + mount[0, 1] * omega_body[1] + mount[0, 2] * omega_body[2]
    w1 = mount[1, 0] * omega_body[0] + mount[1, 1] * omega_body[1] + mount[1, 2] * omega_body[2]
    w2 = mount[2, 0] * omega_body[0] + mount[2, 1] * omega_body[1] + mount[2, 2] * omega_body[2]
    v0 = mount[0, 0] * vb0 + mount[0, 1] * vb1 + mount[0, 2] * vb2
    v1 = mount[1, 0] * vb0 + mount[1, 1] * vb1 + mount[1, 2] * vb2
    v2 = mount[2, 0] * vb0 + mount[2, 1] * vb1 + mount[2, 2] * vb2
    w_norm = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    v_norm = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    best = 0.0
    for i in range(tile_axis.shape[0]):
        a0, a1, a2 = tile_axis[i, 0], tile_axis[i, 1], tile_axis[i, 2]
        c0, c1, c2 = w1 * a2 - w2 * a1, w2 * a0 - w0 * a2, w0 * a1 - w1 * a0
        rot = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2) + w_norm * tile_radius[i]
        c0, c1, c2 = v1 * a2 - v2 * a1, v2 * a0 - v0 * a2, v0 * a1 - v1 * a0
        trans = (math.sqrt(c0 * c0 + c1 * c1 + c2 * c2) + v_norm * tile_radius[i]) / max(tile_depth[i], 0.05)
        best = max(best, tile_gain[i] * (rot + trans))
    return focal * best
