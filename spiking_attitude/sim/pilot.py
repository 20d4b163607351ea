"""Scripted pilot: flies varied segments inside a scene's flight envelope, as a person collecting data would.

A flight is a sequence of segments drawn at random from a menu, each with smooth setpoint profiles:

==============  =========  =============================================================================
segment         mode       what it flies
==============  =========  =============================================================================
hover           position   hold a point (the near-hover part of any real data set)
translate       position   minimum-jerk move to a random point (and height), sometimes turning
height          position   climb or descend to a random height
yaw_spin        position   turn on the spot (minimum-jerk yaw, up to the profile's yaw rate)
attitude_wave   attitude   roll/pitch as a sum of random sinusoids (angle mode, altitude hold)
attitude_steps  attitude   stick "steps" between random tilts with smooth, sometimes fast transitions
rate_snap       rate       acro snaps: smooth rate pulses tilting out and back (+theta, -2 theta, +theta
                           or +theta, -theta) at peak rates of a few hundred deg/s, then levelling
wobble          position   position hold with fast roll/pitch oscillations (0.8-3 Hz) composed onto its
                           attitude: rotation with centimetres of translation (the poster scene's motion)
==============  =========  =============================================================================

Design choices:
- The pilot looks at the true state when it plans a segment (a person sees the drone). Angle-mode and
  acro segments are planned with a point-mass prediction of where they take the vehicle (tilt ->
  acceleration, linear drag) plus the stopping distance; the sign and size of the profile are chosen so
  the prediction stays inside the envelope, otherwise the pilot repositions instead. The flight loop
  also aborts such a segment when the stopping point leaves the envelope, and the pilot recovers with a
  position hold: the envelope is a hard constraint, the prediction only keeps aborts rare.
- Everything random comes from the generator handed in, so a flight is a pure function of its seed.
- The profile (:class:`PilotProfile`) is data: segment weights, tilt and rate ranges, speeds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from spiking_attitude.errors import InputError
from spiking_attitude.sim.control import MODE_ATTITUDE, MODE_POSITION, MODE_RATE, SETPOINT_SIZE
from spiking_attitude.sim.filters import first_order_recursion
from spiking_attitude.sim.quadrotor import GRAVITY

SEGMENT_KINDS = (
    "hover",
    "translate",
    "height",
    "yaw_spin",
    "attitude_wave",
    "attitude_steps",
    "rate_snap",
    "wobble",
)


@dataclass(frozen=True)
class PilotProfile:
    """How a pilot flies: how often each segment comes up and how hard it is flown."""

    name: str
    weights: dict[str, float]  # segment kind -> relative frequency
    tilt_fraction: tuple[float, float] = (0.3, 1.0)  # peak tilt per segment, fraction of the envelope's
    snap_rate_dps: tuple[float, float] = (150.0, 320.0)  # peak body rate of acro snaps
    max_speed: float = 2.5  # m/s, translations
    wave_frequency_hz: tuple[float, float] = (0.25, 1.5)
    yaw_rate_dps: float = 150.0  # peak yaw rate of yaw spins
    step_transition_s: tuple[float, float] = (0.1, 0.35)  # duration of a stick step
    segment_seconds: tuple[float, float] = (1.5, 5.0)
    wobble_frequency_hz: tuple[float, float] = (0.8, 2.5)  # above the position loop's bandwidth
    max_rate_dps: float = 330.0  # cap on the roll/pitch rate a wobble produces

    def __post_init__(self) -> None:
        unknown = set(self.weights) - set(SEGMENT_KINDS)
        if unknown:
            raise InputError("PilotProfile", "weights", f"kinds among {SEGMENT_KINDS}", sorted(unknown))
        if sum(max(0.0, w) for w in self.weights.values()) <= 0:
            raise InputError("PilotProfile", "weights", "at least one positive weight")


PILOT_PROFILES: dict[str, PilotProfile] = {
    "gentle": PilotProfile(
        "gentle",
        {
            "hover": 3,
            "translate": 3,
            "height": 1.5,
            "yaw_spin": 0.7,
            "attitude_wave": 3,
            "attitude_steps": 0.7,
        },
        tilt_fraction=(0.15, 0.5),
        snap_rate_dps=(60.0, 120.0),
        max_speed=1.5,
        wave_frequency_hz=(0.15, 0.8),
        yaw_rate_dps=60.0,
        step_transition_s=(0.3, 0.6),
    ),
    "mixed": PilotProfile(
        "mixed",
        {
            "hover": 1.2,
            "translate": 2.5,
            "height": 1.0,
            "yaw_spin": 0.8,
            "attitude_wave": 3.0,
            "attitude_steps": 2.0,
            "rate_snap": 1.5,
            "wobble": 1.0,
        },
    ),
    "aggressive": PilotProfile(
        "aggressive",
        {
            "hover": 0.4,
            "translate": 2.0,
            "height": 0.6,
            "yaw_spin": 0.8,
            "attitude_wave": 2.0,
            "attitude_steps": 3.0,
            "rate_snap": 3.0,
            "wobble": 1.0,
        },
        tilt_fraction=(0.85, 1.0),
        snap_rate_dps=(200.0, 350.0),
        max_speed=3.5,
        wave_frequency_hz=(0.4, 2.0),
        yaw_rate_dps=200.0,
        step_transition_s=(0.06, 0.25),
    ),
    # poster: rotation-dominant, little translation (fast attitude oscillations displace the vehicle little)
    "rotation": PilotProfile(
        "rotation",
        {
            "hover": 0.3,
            "translate": 0.2,
            "height": 0.1,
            "yaw_spin": 1.0,
            "attitude_wave": 1.0,
            "attitude_steps": 0.5,
            "rate_snap": 1.0,
            "wobble": 5.0,
        },
        tilt_fraction=(0.3, 1.0),
        snap_rate_dps=(120.0, 300.0),
        max_speed=0.6,
        wave_frequency_hz=(0.8, 2.5),
        yaw_rate_dps=150.0,
        step_transition_s=(0.08, 0.25),
        segment_seconds=(1.0, 3.5),
        wobble_frequency_hz=(0.8, 3.0),
    ),
}
#: The scenes' name for the diverse mix the training data is flown with.
PILOT_PROFILES["training"] = PILOT_PROFILES["mixed"]


@dataclass(frozen=True)
class FlightEnvelope:
    """Where and how a scene may be flown. World NED with the floor at ``z = 0`` (height ``h`` is
    ``z = -h``); ``centre`` and ``half_extent`` bound x (north) and y (east) [m]."""

    centre: tuple[float, float] = (0.0, 0.0)
    half_extent: tuple[float, float] = (3.0, 3.0)
    min_height: float = 0.8
    max_height: float = 2.5
    max_tilt_deg: float = 30.0
    profile: str | PilotProfile = "mixed"
    wind_scale: float = 1.0  # multiplies the flight config's wind (0: calm hall)
    start_height: float | None = None  # default: mid-way between min and max height

    def __post_init__(self) -> None:
        if len(self.centre) != 2 or len(self.half_extent) != 2 or min(self.half_extent) <= 0.1:
            raise InputError("FlightEnvelope", "half_extent", "two half-widths above 0.1 m", self.half_extent)
        if not (0.05 <= self.min_height < self.max_height):
            raise InputError(
                "FlightEnvelope",
                "min_height/max_height",
                "0.05 <= min < max [m]",
                (self.min_height, self.max_height),
            )
        if not (3.0 <= self.max_tilt_deg <= 60.0):
            raise InputError("FlightEnvelope", "max_tilt_deg", "between 3 and 60 degrees", self.max_tilt_deg)
        if isinstance(self.profile, str) and self.profile not in PILOT_PROFILES:
            raise InputError("FlightEnvelope", "profile", f"one of {sorted(PILOT_PROFILES)}", self.profile)
        if self.wind_scale < 0:
            raise InputError("FlightEnvelope", "wind_scale", "a non-negative factor", self.wind_scale)
        if self.start_height is not None and not (self.min_height <= self.start_height <= self.max_height):
            raise InputError(
                "FlightEnvelope", "start_height", "inside [min_height, max_height]", self.start_height
            )

    @property
    def pilot_profile(self) -> PilotProfile:
        return PILOT_PROFILES[self.profile] if isinstance(self.profile, str) else self.profile

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)`` NED corners of the allowed box."""
        lo = np.array(
            [self.centre[0] - self.half_extent[0], self.centre[1] - self.half_extent[1], -self.max_height]
        )
        hi = np.array(
            [self.centre[0] + self.half_extent[0], self.centre[1] + self.half_extent[1], -self.min_height]
        )
        return lo, hi

    def inner_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The box segments are planned in: the envelope less a margin for overshoot."""
        lo, hi = self.bounds
        mxy = min(0.5, 0.25 * min(self.half_extent))
        mz = min(0.3, 0.25 * (self.max_height - self.min_height))
        margin = np.array([mxy, mxy, mz])
        return lo + margin, hi - margin

    def guard_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The box the pilot keeps predicted stopping points in (the flight loop aborts a segment whose
        actual stopping point leaves the envelope itself: the difference absorbs prediction errors)."""
        lo, hi = self.bounds
        gxy = min(0.1, 0.2 * min(self.half_extent))
        gz = min(0.1, 0.1 * (self.max_height - self.min_height))
        margin = np.array([gxy, gxy, gz])
        return lo + margin, hi - margin

    def contains(self, position: np.ndarray, tolerance: float = 0.0) -> np.ndarray:
        lo, hi = self.bounds
        p = np.asarray(position, dtype=np.float64)
        return np.all((p >= lo - tolerance) & (p <= hi + tolerance), axis=-1)

    @property
    def start_position(self) -> np.ndarray:
        h = self.start_height if self.start_height is not None else 0.5 * (self.min_height + self.max_height)
        return np.array([self.centre[0], self.centre[1], -h])


ABORT_NEVER = 0  # position segments: the position loop keeps the vehicle in
ABORT_ON_STOP_POINT = 1  # angle-mode/acro: when the predicted stopping point leaves the envelope
ABORT_ON_POSITION = 2  # wobble: when the vehicle leaves the planning box


class Segment(NamedTuple):
    kind: str
    mode: int
    setpoints: np.ndarray  # (m, SETPOINT_SIZE), one row per control tick (layout: control.encode)
    abortable: (
        int  # how the flight loop may cut it short: ABORT_NEVER, ABORT_ON_STOP_POINT, ABORT_ON_POSITION
    )


class PilotView(NamedTuple):
    """What the pilot sees when planning the next segment."""

    position: np.ndarray
    velocity: np.ndarray
    attitude: np.ndarray  # roll, pitch, yaw
    acceleration: np.ndarray  # NED [m/s^2]


# ----------------------------------------------------------------------------------- profile helpers


def min_jerk(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-jerk blend ``s(tau)`` from 0 to 1 over n samples and its derivative ``ds/dtau``."""
    tau = np.linspace(0.0, 1.0, n) if n > 1 else np.ones(1)
    s = tau**3 * (10 - 15 * tau + 6 * tau * tau)
    ds = 30 * tau**2 * (1 - tau) ** 2
    return s, ds


def smooth_window(n: int, ramp: int) -> np.ndarray:
    """1 in the middle, raised-cosine ramps of ``ramp`` samples at both ends."""
    w = np.ones(n)
    ramp = max(1, min(ramp, n // 2))
    edge = 0.5 * (1 - np.cos(np.pi * np.arange(ramp) / ramp))
    w[:ramp] = edge
    w[n - ramp :] = edge[::-1]
    return w


def quintic(p0: np.ndarray, v0: np.ndarray, target: np.ndarray, seconds: float, dt: float):
    """Positions and velocities ``(n, 3)`` from ``(p0, v0)`` at rest-acceleration to ``target`` at rest,
    minimum-jerk with the initial velocity as a boundary condition."""
    n = max(2, round(seconds / dt))
    t = (np.arange(n) * dt)[:, None]
    T = (n - 1) * dt
    d = target - p0
    c3 = (20 * d - 12 * v0 * T) / (2 * T**3)
    c4 = (-30 * d + 16 * v0 * T) / (2 * T**4)
    c5 = (12 * d - 6 * v0 * T) / (2 * T**5)
    pos = p0 + v0 * t + c3 * t**3 + c4 * t**4 + c5 * t**5
    vel = v0 + 3 * c3 * t**2 + 4 * c4 * t**3 + 5 * c5 * t**4
    return pos, vel


def raised_cosine_pulse(n: int) -> np.ndarray:
    """A smooth bump of n samples with peak 1 (area n/2 samples)."""
    return 0.5 * (1 - np.cos(2 * np.pi * (np.arange(n) + 0.5) / n))


def remove_drift(profile: np.ndarray, window: np.ndarray, dt: float) -> np.ndarray:
    """Subtract smooth multiples of ``window`` and ``window * t`` so that the tilt profile's integral and
    first moment vanish: with acceleration ~ g * tilt, the vehicle ends at rest where it started."""
    t = np.arange(profile.shape[0]) * dt
    basis = np.stack([window, window * (t - t.mean())])
    moments = np.stack([np.ones_like(t), t]) * dt  # integral and first moment
    gram = moments @ basis.T
    coef = np.linalg.solve(gram, moments @ profile)
    return profile - coef @ basis


def _empty(n: int) -> np.ndarray:
    return np.full((n, SETPOINT_SIZE), np.nan)


def position_rows(pos: np.ndarray, vel: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    sp = _empty(pos.shape[0])
    sp[:, 0:3] = pos
    sp[:, 3:6] = vel
    sp[:, 8] = yaw
    sp[:, 9:12] = 0.0
    return sp


def attitude_rows(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray, z: float) -> np.ndarray:
    sp = _empty(roll.shape[0])
    sp[:, 2] = z
    sp[:, 5] = 0.0
    sp[:, 6] = roll
    sp[:, 7] = pitch
    sp[:, 8] = yaw
    sp[:, 9:12] = 0.0
    return sp


def rate_rows(rates: np.ndarray, z: float) -> np.ndarray:
    sp = _empty(rates.shape[0])
    sp[:, 2] = z
    sp[:, 5] = 0.0
    sp[:, 9:12] = rates
    return sp


def predict_positions(
    roll: np.ndarray,
    pitch: np.ndarray,
    yaw: np.ndarray,
    p0: np.ndarray,
    v0: np.ndarray,
    dt: float,
    drag: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Point-mass prediction of the horizontal path under an attitude profile with altitude hold."""

    cr, sr, cp, sp_, cy, sy = (
        np.cos(roll),
        np.sin(roll),
        np.cos(pitch),
        np.sin(pitch),
        np.cos(yaw),
        np.sin(yaw),
    )
    z_x = cy * sp_ * cr + sy * sr
    z_y = sy * sp_ * cr - cy * sr
    z_z = np.maximum(cp * cr, 0.3)
    acc = -GRAVITY * np.column_stack([z_x, z_y]) / z_z[:, None]
    a = 1.0 - drag * dt
    # v[k] = a v[k-1] + dt acc[k], starting from v0
    vel = first_order_recursion(acc, a, dt, np.ascontiguousarray(v0[:2], dtype=np.float64))
    pos = p0[:2] + np.cumsum(vel, axis=0) * dt
    return pos, vel


REACTION_S = 0.25  # time for a position hold to reverse the present tilt (attitude loop ~ 1 / 6.5 s, twice)


def stop_point(position, velocity, acceleration, lead_s: float, brake_acc: float) -> np.ndarray:
    """Where a position hold engaged now brings the vehicle to rest (conservative estimate): the present
    acceleration goes on for ``REACTION_S``, then the velocity decays with the velocity loop's time
    constant ``lead_s`` plus a braking term."""
    t = REACTION_S
    p1 = position + velocity * t + 0.5 * acceleration * t * t
    v1 = velocity + acceleration * t
    return p1 + v1 * lead_s + v1 * np.abs(v1) / (2 * brake_acc)


# ----------------------------------------------------------------------------------- the pilot


@dataclass
class Pilot:
    """Chooses and shapes segments; ``next_segment(view)`` and ``recovery(view)`` (thin stateful shell
    around the generator: all randomness comes from ``rng``)."""

    envelope: FlightEnvelope
    dt: float
    rng: np.random.Generator
    drag: float = 0.35  # horizontal mass-normalised drag used by the prediction
    brake_acc: float = 5.0  # m/s^2 assumed when predicting a stop ...
    brake_lead_s: float = 0.6  # ... after this lead time (velocity-loop time constant, 1 / 1.8 s)
    _last_kind: str = field(default="", init=False)

    @property
    def profile(self) -> PilotProfile:
        return self.envelope.pilot_profile

    # -- helpers -----------------------------------------------------------------------------------
    def _n(self, seconds: float) -> int:
        return max(2, round(seconds / self.dt))

    def _max_tilt(self) -> float:
        return math.radians(self.envelope.max_tilt_deg)

    def _clamp_inner(self, p: np.ndarray) -> np.ndarray:
        lo, hi = self.envelope.inner_bounds()
        return np.clip(p, lo, hi)

    def stop_point(self, position: np.ndarray, velocity: np.ndarray, acceleration=0.0) -> np.ndarray:
        return stop_point(position, velocity, acceleration, self.brake_lead_s, self.brake_acc)

    def _view_stop(self, view: PilotView) -> np.ndarray:
        return self.stop_point(view.position, view.velocity, view.acceleration)

    def _random_point(self) -> np.ndarray:
        lo, hi = self.envelope.inner_bounds()
        return self.rng.uniform(lo, hi)

    def _tilt_peak(self) -> float:
        return self._max_tilt() * self.rng.uniform(*self.profile.tilt_fraction)

    # -- menu --------------------------------------------------------------------------------------
    def next_segment(self, view: PilotView) -> list[Segment]:
        """The next segment(s) to fly (an acro snap comes with the levelling that follows it)."""
        weights = self.profile.weights
        kinds = [k for k in SEGMENT_KINDS if weights.get(k, 0) > 0]
        w = np.array([weights[k] for k in kinds], dtype=np.float64)
        kind = kinds[int(self.rng.choice(len(kinds), p=w / w.sum()))]
        make = getattr(self, f"_{kind}")
        segments = make(view)
        if segments is None:  # no safe way to fly it from here: reposition towards the middle
            segments = self._translate(view, towards_centre=True)
        self._last_kind = segments[0].kind
        return segments

    def recovery(self, view: PilotView) -> list[Segment]:
        """Stop and hold inside the envelope (after the flight loop aborted a segment)."""
        return self._hold("recovery", view, self._n(1.2))

    def _move(self, kind: str, view: PilotView, target: np.ndarray, seconds: float, yaw_turn: float = 0.0):
        """A position segment flying a quintic from the present state to ``target``; a plain hold at the
        stopping point when that path would leave the inner box."""
        pos, vel = quintic(view.position, view.velocity, target, seconds, self.dt)
        if not self._path_inside(pos, vel):
            return self._hold("hover", view, self._n(min(seconds, 1.5)))
        n = pos.shape[0]
        yaw = view.attitude[2] + min_jerk(n)[0] * yaw_turn
        return [Segment(kind, MODE_POSITION, position_rows(pos, vel, yaw), ABORT_NEVER)]

    def _hold(self, kind: str, view: PilotView, n: int) -> list[Segment]:
        target = self._clamp_inner(self._view_stop(view))
        pos = np.tile(target, (n, 1))
        return [
            Segment(
                kind, MODE_POSITION, position_rows(pos, np.zeros((n, 3)), np.full(n, view.attitude[2])), False
            )
        ]

    def _hover(self, view: PilotView) -> list[Segment]:
        target = self._clamp_inner(self._view_stop(view))
        target = self._clamp_inner(target + self.rng.normal(0, 0.1, 3) * np.array([1, 1, 0.3]))
        return self._move("hover", view, target, self.rng.uniform(0.8, 3.0))

    def _translate(self, view: PilotView, towards_centre: bool = False) -> list[Segment]:
        start = self._clamp_inner(self._view_stop(view))
        target = self._random_point()
        if towards_centre:
            target = self._clamp_inner(0.5 * (target + self.envelope.start_position))
        elif self.rng.uniform() < 0.5:
            target[2] = start[2]
        # a segment lasts what the profile says; a far target is brought nearer rather than flown slowly
        seconds = self.rng.uniform(*self.profile.segment_seconds)
        speed = self.rng.uniform(0.3, 1.0) * self.profile.max_speed
        offset = target - view.position
        dist = float(np.linalg.norm(offset))
        reach = speed * seconds / 1.875  # minimum-jerk peak speed = 1.875 distance / duration
        if dist > reach:
            target = view.position + offset * (reach / dist)
        else:
            seconds = max(1.0, 1.875 * dist / speed)
        turn = self.rng.uniform(-np.pi / 2, np.pi / 2) if self.rng.uniform() < 0.35 else 0.0
        return self._move("translate", view, target, seconds, turn)

    def _height(self, view: PilotView) -> list[Segment]:
        target = self._clamp_inner(self._view_stop(view))
        lo, hi = self.envelope.inner_bounds()
        target[2] = self.rng.uniform(lo[2], hi[2])
        speed = self.rng.uniform(0.3, 1.2)
        seconds = min(6.0, max(1.0, 1.875 * abs(target[2] - view.position[2]) / speed))
        return self._move("height", view, target, seconds)

    def _yaw_spin(self, view: PilotView) -> list[Segment]:
        start = self._clamp_inner(self._view_stop(view))
        seconds = self.rng.uniform(*self.profile.segment_seconds)
        peak = math.radians(self.rng.uniform(0.3, 1.0) * self.profile.yaw_rate_dps)
        angle = min(2 * np.pi, peak * seconds / 1.875) * self.rng.choice([-1.0, 1.0])
        n = self._n(seconds)
        s, _ = min_jerk(n)
        yaw = view.attitude[2] + s * angle
        pos = np.tile(start, (n, 1))
        return [Segment("yaw_spin", MODE_POSITION, position_rows(pos, np.zeros((n, 3)), yaw), ABORT_NEVER)]

    def _wobble(self, view: PilotView) -> list[Segment]:
        """Hold position and oscillate roll/pitch on top of the position loop's attitude."""
        prof = self.profile
        seconds = self.rng.uniform(*prof.segment_seconds)
        n = self._n(seconds)
        t = np.arange(n) * self.dt
        window = smooth_window(n, self._n(min(0.4, seconds / 4)))
        # the cascade with rate feed-forward and ~30 ms of rate-loop lag amplifies 1-3 Hz attitude
        # oscillations by up to ~25 %: plan amplitude and rate with that headroom
        gain = 1.25
        peak = max(0.0, self._tilt_peak() - math.radians(2.0)) / gain
        # displacement of a tilt oscillation A sin(2 pi f t): g A / (2 pi f)^2; keep it to a fraction of
        # the envelope so the hold stays inside
        lo, hi = self.envelope.inner_bounds()
        allowed = 0.2 * float(np.min(hi[:2] - lo[:2]))
        offsets = []
        share = [1.0, self.rng.uniform(0.0, 1.0)]
        if self.rng.uniform() < 0.5:
            share.reverse()
        for axis in range(2):
            k = int(self.rng.integers(1, 4))
            f = np.exp(self.rng.uniform(*np.log(prof.wobble_frequency_hz), size=k))
            amp = self.rng.uniform(0.2, 1.0, size=k)
            phase = self.rng.uniform(0, 2 * np.pi, size=k)
            wave = np.sum(amp[:, None] * np.sin(2 * np.pi * f[:, None] * t[None] + phase[:, None]), axis=0)
            wave = remove_drift(wave * window, window, self.dt)
            top = np.max(np.abs(wave))
            if top <= 0:
                offsets.append(wave)
                continue
            scale = peak * share[axis] / top
            displacement = GRAVITY * scale * np.sum(amp / (2 * np.pi * f) ** 2)
            if displacement > allowed:
                scale *= allowed / displacement
            offsets.append(wave * scale)
        roll, pitch = self._limit_tilt(offsets[0], offsets[1])
        fastest = max(np.abs(np.gradient(roll, self.dt)).max(), np.abs(np.gradient(pitch, self.dt)).max())
        if fastest * gain > math.radians(prof.max_rate_dps):
            roll, pitch = np.array([roll, pitch]) * (math.radians(prof.max_rate_dps) / (gain * fastest))
        # hold the middle of the planning box's reach from here: a wobble started near a wall drifts back
        target = self._clamp_inner(0.5 * (self._view_stop(view) + self.envelope.start_position))
        target[2] = self._hold_z(view)
        yaw = np.full(n, view.attitude[2])
        # the small path the wobble itself produces goes into the setpoint, so that the position loop
        # does not fight it (it would add tilt in phase with the offset and overshoot both tilt and rate)
        path, path_vel = predict_positions(roll, pitch, yaw, np.zeros(3), np.zeros(3), self.dt, self.drag)
        pos = np.tile(target, (n, 1))
        vel = np.zeros((n, 3))
        pos[:, :2] += path
        vel[:, :2] = path_vel
        rows = position_rows(pos, vel, yaw)
        rows[:, 6] = roll
        rows[:, 7] = pitch
        # rate feed-forward of the offset, so the attitude loop (about 1 Hz) does not filter it away
        rows[:, 9] = np.gradient(roll, self.dt)
        rows[:, 10] = np.gradient(pitch, self.dt)
        return [Segment("wobble", MODE_POSITION, rows, ABORT_ON_POSITION)]

    def _fit_attitude(self, view: PilotView, roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray):
        """Signs and scale of (roll, pitch) profiles that keep the predicted path inside; None if none."""
        signs = [(1, 1), (1, -1), (-1, 1), (-1, -1)]
        order = self.rng.permutation(4)
        for scale in (1.0, 0.7, 0.5, 0.35):
            for i in order:
                sr, sp = signs[i]
                r, p = sr * scale * roll, sp * scale * pitch
                pos, vel = predict_positions(r, p, yaw, view.position, view.velocity, self.dt, self.drag)
                if self._path_inside(pos, vel):
                    return r, p
        return None

    def _limit_tilt(self, roll: np.ndarray, pitch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Scale (roll, pitch) where the combined tilt would exceed the envelope's limit."""
        tilt = np.hypot(roll, pitch)
        scale = np.minimum(1.0, self._max_tilt() / np.maximum(tilt, 1e-9))
        return roll * scale, pitch * scale

    def _path_inside(self, pos: np.ndarray, vel: np.ndarray) -> bool:
        """Whether a predicted path (horizontal, or 3-D) and the stop after it stay in the inner box, or,
        where the path starts outside it, get no further out than the start."""
        d = pos.shape[1]
        lo, hi = self.envelope.inner_bounds()
        lo = np.minimum(lo[:d], pos[0])
        hi = np.maximum(hi[:d], pos[0])
        if not (np.all(pos >= lo) and np.all(pos <= hi)):
            return False
        # the flight loop's abort rule, applied to the prediction
        acc = np.gradient(vel, self.dt, axis=0) if vel.shape[0] > 1 else np.zeros_like(vel)
        stops = self.stop_point(pos, vel, acc)
        glo, ghi = self.envelope.guard_bounds()
        glo = np.minimum(glo[:d], stops[0])
        ghi = np.maximum(ghi[:d], stops[0])
        return bool(np.all(stops >= glo) and np.all(stops <= ghi))

    def _hold_z(self, view: PilotView) -> float:
        lo, hi = self.envelope.inner_bounds()
        return float(np.clip(view.position[2], lo[2], hi[2]))

    def _attitude_wave(self, view: PilotView) -> list[Segment] | None:
        prof = self.profile
        seconds = self.rng.uniform(*prof.segment_seconds)
        n = self._n(seconds)
        t = np.arange(n) * self.dt
        ramp = self._n(min(0.5, seconds / 4))
        window = smooth_window(n, ramp)
        axes = []
        share = [1.0, self.rng.uniform(0.2, 1.0)]
        if self.rng.uniform() < 0.5:
            share.reverse()
        for axis in range(2):
            k = int(self.rng.integers(1, 4))
            f = np.exp(self.rng.uniform(*np.log(prof.wave_frequency_hz), size=k))
            amp = self.rng.uniform(0.2, 1.0, size=k)
            phase = self.rng.uniform(0, 2 * np.pi, size=k)
            wave = np.sum(amp[:, None] * np.sin(2 * np.pi * f[:, None] * t[None] + phase[:, None]), axis=0)
            wave = remove_drift(wave * window, window, self.dt)
            peak = np.max(np.abs(wave))
            axes.append(wave / peak * self._tilt_peak() * share[axis] if peak > 0 else wave)
        # fade out whatever tilt the previous segment left, then the wave
        fade = 1.0 - smooth_window(2 * ramp, ramp)[:ramp]
        lead = np.zeros(n)
        lead[:ramp] = fade
        yaw_rate = math.radians(self.rng.uniform(-30, 30))
        yaw = view.attitude[2] + yaw_rate * t
        fit = self._fit_attitude(view, axes[0], axes[1], yaw)
        if fit is None:
            return None
        roll, pitch = self._limit_tilt(fit[0] + lead * view.attitude[0], fit[1] + lead * view.attitude[1])
        return [
            Segment(
                "attitude_wave",
                MODE_ATTITUDE,
                attitude_rows(roll, pitch, yaw, self._hold_z(view)),
                ABORT_ON_STOP_POINT,
            )
        ]

    def _attitude_steps(self, view: PilotView) -> list[Segment] | None:
        prof = self.profile
        n_steps = int(self.rng.integers(2, 6))
        roll_parts, pitch_parts = [], []
        current = np.array(view.attitude[:2], dtype=np.float64)
        target = np.zeros(2)
        for i in range(n_steps + 1):
            if i == n_steps:
                target = np.zeros(2)
            elif i == 0 or self.rng.uniform() < 0.3:
                ang = self.rng.uniform(0, 2 * np.pi)
                target = self._tilt_peak() * np.array([math.cos(ang), math.sin(ang)])
            else:  # mostly reverse the previous stick input, as a pilot stopping a drift
                target = -target * self.rng.uniform(0.6, 1.0) + self.rng.normal(0, 0.05, 2)
            norm = np.linalg.norm(target)
            if norm > self._max_tilt():
                target *= self._max_tilt() / norm
            m = self._n(self.rng.uniform(*prof.step_transition_s))
            s, _ = min_jerk(m)
            hold = self._n(self.rng.uniform(0.1, 0.6)) if i < n_steps else self._n(0.2)
            seg = np.vstack([current + s[:, None] * (target - current), np.tile(target, (hold, 1))])
            roll_parts.append(seg[:, 0])
            pitch_parts.append(seg[:, 1])
            current = target
        roll = np.concatenate(roll_parts)
        pitch = np.concatenate(pitch_parts)
        n = roll.shape[0]
        yaw = np.full(n, view.attitude[2])
        # the first transition starts at the present attitude: keep that part unsigned/unscaled
        window = smooth_window(n, self._n(0.25))
        rel_roll = remove_drift(roll - roll[0], window, self.dt)
        rel_pitch = remove_drift(pitch - pitch[0], window, self.dt)
        fit = self._fit_attitude(view, rel_roll, rel_pitch, yaw)
        if fit is None:
            return None
        # release the previous segment's tilt smoothly
        decay = 1.0 - min_jerk(min(n, self._n(0.3)))[0]
        offset = np.zeros(n)
        offset[: decay.shape[0]] = decay
        roll, pitch = self._limit_tilt(fit[0] + offset * view.attitude[0], fit[1] + offset * view.attitude[1])
        seg = Segment(
            "attitude_steps", MODE_ATTITUDE, attitude_rows(roll, pitch, yaw, self._hold_z(view)), True
        )
        return [seg]

    def _rate_snap(self, view: PilotView) -> list[Segment] | None:
        prof = self.profile
        peak = math.radians(self.rng.uniform(*prof.snap_rate_dps))
        direction = self.rng.uniform(0, 2 * np.pi)
        if self.rng.uniform() < 0.6:  # pure roll or pure pitch most of the time
            direction = float(self.rng.integers(0, 4)) * np.pi / 2
        axis = np.array([math.cos(direction), math.sin(direction)])
        present = float(np.hypot(view.attitude[0], view.attitude[1]))
        theta = min(self._tilt_peak(), self._max_tilt() - present - math.radians(1.0))
        if theta < math.radians(5.0):
            return None
        pattern = [1.0, -2.0, 1.0] if self.rng.uniform() < 0.6 else [1.0, -1.0]
        parts = []
        for k, mult in enumerate(pattern):
            angle = abs(mult) * theta
            m = self._n(2 * angle / peak)
            pulse = raised_cosine_pulse(m) * peak * math.copysign(1.0, mult)
            parts.append(pulse)
            if k < len(pattern) - 1:
                parts.append(np.zeros(self._n(self.rng.uniform(0.0, 0.15))))
        rate = np.concatenate(parts)
        n = rate.shape[0]
        # the tilt this produces, for the envelope check (small angles: tilt = integral of rate)
        tilt = np.cumsum(rate) * self.dt
        roll = view.attitude[0] + axis[0] * tilt
        pitch = view.attitude[1] + axis[1] * tilt
        yaw = np.full(n, view.attitude[2])
        pos, vel = predict_positions(roll, pitch, yaw, view.position, view.velocity, self.dt, self.drag)
        if not self._path_inside(pos, vel):
            axis = -axis
            roll = view.attitude[0] + axis[0] * tilt
            pitch = view.attitude[1] + axis[1] * tilt
            pos, vel = predict_positions(roll, pitch, yaw, view.position, view.velocity, self.dt, self.drag)
            if not self._path_inside(pos, vel):
                return None
        rates = np.zeros((n, 3))
        rates[:, 0] = axis[0] * rate
        rates[:, 1] = axis[1] * rate
        z = self._hold_z(view)
        level_n = self._n(self.rng.uniform(0.3, 0.6))
        level = attitude_rows(np.zeros(level_n), np.zeros(level_n), np.full(level_n, view.attitude[2]), z)
        return [
            Segment("rate_snap", MODE_RATE, rate_rows(rates, z), ABORT_ON_STOP_POINT),
            Segment("level", MODE_ATTITUDE, level, ABORT_ON_STOP_POINT),
        ]
