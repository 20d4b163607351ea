"""Closed loop: the simulator's drone hovers on the network's roll, pitch, p and q.

``fly(stepper, ClosedLoopConfig(...)) -> FlightResult``: a position hold at the scene's start point. The
event camera renders the flight as it is flown; its events stream through the
:class:`~spiking_attitude.control.StreamingEngine`; each estimate reaches the controller at
``frame end + delay``; yaw, yaw rate, velocity and position come from the flight controller's estimator
and the external sensor, as on the paper's drone. The flight starts on the flight controller's
estimate, switches to the network at ``switch_s`` (the network runs from the start, so its memory is
warm) and resets the rate integrator at the switch, as the paper does.

Design choices:
- **Causality by construction.** The camera asks for poses; :class:`LivePoses` answers by flying the
  drone up to the time asked (``loop_kernel.fly_ticks``). Every whole render step of the camera ends at
  or before the next frame boundary (``step_boundary_us``), and before flying on, every event the camera
  has finished is binned and every finished frame run. So the controller at tick ``t`` can use any
  estimate whose frame ended at or before ``t - delay``, and never one from the future.
- **Rate** ``rate_hz`` sets the frame length (``1e6 / rate_hz`` us): frames tile time, so every event is
  seen once; the network was trained on 5 ms frames, so other rates also change what it sees (what
  the paper's rate study measures). ``delay_ms`` is added to the frame's end time; the runtime's own
  compute time is measured and reported (``latency``), not added: the simulation waits for it.
- ``estimator="fc"`` flies the flight controller's estimate throughout (no camera, no network): the
  baseline of every table, and a fast test of the loop.
- A divergence (tilt above ``max_tilt_deg``, more than ``max_distance_m`` from the hold point, a
  non-finite state) ends the flight at that tick; the result says when and why, and is still written.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from spiking_attitude.control.engine import EngineConfig, InputAdaptation, Stepper, StreamingEngine
from spiking_attitude.control.loop_kernel import DIVERGED_NONE, DIVERGENCE_REASONS, fly_ticks
from spiking_attitude.errors import InputError

ESTIMATORS = ("network", "fc")
_LOGGED = ("position", "velocity", "quaternion", "body_rate", "fc_attitude", "fc_rate", "used")


@dataclass(frozen=True)
class ClosedLoopConfig:
    scene: str = "arena"
    duration_s: float = 60.0
    rate_hz: float = 200.0
    delay_ms: float = 0.0
    switch_s: float = 3.0
    seed: int = 0
    estimator: str = "network"
    max_tilt_deg: float = 45.0
    max_distance_m: float = 3.0
    event_budget: int | None = None
    burst_policy: str = "cap"

    def __post_init__(self) -> None:
        from spiking_attitude.sim.scenes import available

        if self.scene not in available():
            raise InputError(None, "--scene", f"one of {', '.join(available())}", repr(self.scene))
        if not (self.duration_s > 0 and math.isfinite(self.duration_s)):
            raise InputError(None, "--duration", "a positive number of seconds", str(self.duration_s))
        if not (0 < self.rate_hz <= 1000):
            raise InputError(None, "--rate-hz", "a rate in (0, 1000] Hz", str(self.rate_hz))
        period = 1e6 / self.rate_hz
        if abs(period - round(period / 1000) * 1000) > 1e-6:
            raise InputError(
                None, "--rate-hz", "a rate whose period is a whole number of 1 ms ticks", str(self.rate_hz)
            )
        if not (self.delay_ms >= 0 and math.isfinite(self.delay_ms)):
            raise InputError(None, "--delay-ms", "a non-negative delay in milliseconds", str(self.delay_ms))
        if not (0 <= self.switch_s < self.duration_s):
            raise InputError(
                None, "--switch-s", f"a switch time in [0, {self.duration_s}) s", str(self.switch_s)
            )
        if self.estimator not in ESTIMATORS:
            raise InputError(None, "--estimator", f"one of {', '.join(ESTIMATORS)}", repr(self.estimator))

    @property
    def period_us(self) -> int:
        return round(1e6 / self.rate_hz)


# ------------------------------------------------------------------------------------------ the flight


class LiveFlight:
    """The drone's state, pre-drawn noise and logs at 1 kHz; :meth:`advance` flies ticks."""

    def __init__(self, config: ClosedLoopConfig, flight_config=None) -> None:
        from spiking_attitude.sim import FlightConfig, build_scene
        from spiking_attitude.sim.control import PositionSetpoint
        from spiking_attitude.sim.estimator import initial_state
        from spiking_attitude.sim.quadrotor import hover_state
        from spiking_attitude.sim.sensors import draw_external_noise, draw_imu_noise
        from spiking_attitude.sim.wind import wind_series

        self.config = config
        self.flight_config = fc = flight_config or FlightConfig()
        self.world = build_scene(config.scene, 0)
        envelope = self.world.envelope
        rate = float(fc.rate_hz)
        self.tick_us = round(1e6 / rate)
        self.dt = 1.0 / rate
        self.n = round(config.duration_s * rate)  # ticks; poses at 0 .. n
        rng_pilot, rng_imu, rng_ext, rng_wind = (
            np.random.default_rng(s) for s in np.random.SeedSequence(int(config.seed)).spawn(4)
        )
        self.qp = fc.quadrotor.kernel()
        self.gk = fc.controller.kernel()
        self.ek = fc.estimator.kernel(rate)
        self.imu = draw_imu_noise(fc.imu, self.n + 1, rate, rng_imu)
        self.ext_noise = draw_external_noise(fc.external_sensor, self.n + 1, rng_ext)
        self.wind = wind_series(fc.wind, self.n + 1, self.dt, rng_wind, envelope.wind_scale)
        self.ext_every = round(rate / fc.external_sensor.rate_hz)
        self.hold = np.asarray(envelope.start_position, dtype=np.float64).copy()
        yaw = float(rng_pilot.uniform(-np.pi, np.pi))
        self.x = hover_state(fc.quadrotor, self.hold, yaw=yaw).to_vector()
        self.mode, self.sp = PositionSetpoint(position=self.hold, yaw=yaw).encode()
        from spiking_attitude.geometry import euler_from_quat

        self.cs = np.zeros(25)
        self.es = initial_state(*euler_from_quat(self.x[6:10]))
        self.phases = self.imu.vibration_phases.copy()
        self.ext = np.zeros(8)
        self.ext[0:3], self.ext[3:6] = self.x[3:6], self.x[0:3]
        self.held = np.zeros(4)
        m = self.n + 1
        self.log = {
            "position": np.zeros((m, 3)),
            "velocity": np.zeros((m, 3)),
            "quaternion": np.zeros((m, 4)),
            "body_rate": np.zeros((m, 3)),
            "fc_attitude": np.full((m, 3), np.nan),
            "fc_rate": np.full((m, 3), np.nan),
            "used": np.full((m, 4), np.nan),
        }
        self.log["position"][0], self.log["velocity"][0] = self.x[0:3], self.x[3:6]
        self.log["quaternion"][0], self.log["body_rate"][0] = self.x[6:10], self.x[10:13]
        self.k = 0  # ticks flown: poses known at ticks 0 .. k
        self.switch_tick = round(config.switch_s * rate) if config.estimator == "network" else self.n + 1
        self.on_network = False
        self.network = np.zeros(4)
        self.last_control_tick = 0
        self.divergence: tuple[int, int] | None = None  # (tick, code)

    def _run(self, k1: int, use_network: bool, control_now: bool) -> None:
        im, en = self.imu, self.ext_noise
        k0 = self.k
        dt_control = max(1, k0 - self.last_control_tick) * self.dt
        fc = self.flight_config
        k_next, code = fly_ticks(
            *(self.k, k1, self.x, self.cs, self.es, self.phases, self.ext, self.held, self.mode, self.sp),
            *(use_network, control_now, self.network, dt_control, self.qp, self.gk, self.ek, self.dt),
            *(int(fc.physics_substeps), self.ext_every, self.wind, im.gyro_white, im.accel_white),
            *(im.gyro_bias, im.accel_bias, im.vibration_directions, float(fc.imu.vibration_accel)),
            *(float(fc.imu.vibration_gyro), float(fc.imu.gyro_range), float(fc.imu.accel_range)),
            *(en.velocity, en.position, en.heading, self.hold, math.radians(self.config.max_tilt_deg)),
            *(float(self.config.max_distance_m), *(self.log[name] for name in _LOGGED)),
        )
        self.k = int(k_next)
        if not use_network:
            self.last_control_tick = self.k - 1
        elif control_now:
            self.last_control_tick = k0
        if code != DIVERGED_NONE:
            self.divergence = (self.k, int(code))

    def switch_to_network(self) -> None:
        """Reset the rate integrator (and the D-term's memory, so the new source gives no kick)."""
        self.cs[9:12] = 0.0
        self.cs[12:14] = self.network[2:4]
        self.cs[15:18] = 0.0
        self.on_network = True

    def advance(self, k_target: int, arrivals: list[tuple[int, np.ndarray]]) -> None:
        """Fly to tick ``k_target`` (poses known up to it); ``arrivals`` are ``(tick, estimate)`` in time
        order, consumed (popped) as they reach the controller."""
        k_target = min(int(k_target), self.n)
        while self.k < k_target and self.divergence is None:
            if not self.on_network and self.k >= self.switch_tick:
                # the newest estimate already arrived is flown on from the switch on
                while arrivals and arrivals[0][0] <= self.k:
                    self.network[:] = arrivals.pop(0)[1]
                self.switch_to_network()
                self._run(self.k + 1, True, True)
                continue
            if not self.on_network:
                self._run(max(min(k_target, self.switch_tick), self.k + 1), False, False)
                continue
            fresh = False
            while arrivals and arrivals[0][0] <= self.k:
                self.network[:] = arrivals.pop(0)[1]
                fresh = True
            stop = min(k_target, arrivals[0][0] if arrivals else k_target)
            self._run(max(stop, self.k + 1), True, fresh)

    def poses(self, times_us: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        from spiking_attitude.sim.trajectory import _interpolate

        times = np.atleast_1d(np.asarray(times_us, dtype=np.float64))
        out_r = np.empty((times.shape[0], 3, 3))
        out_p = np.empty((times.shape[0], 3))
        k = max(self.k, 1)
        _interpolate(
            self.log["quaternion"][: k + 1],
            self.log["position"][: k + 1],
            0.0,
            float(self.tick_us),
            times,
            out_r,
            out_p,
        )
        return out_r, out_p


class _Diverged(Exception):
    """Raised through the camera's generator to end it when the flight diverged."""


@dataclass
class FlightResult:
    config: ClosedLoopConfig
    flight: LiveFlight
    estimates_t_end_us: np.ndarray  # (E,) frame end times
    estimates: np.ndarray  # (E, 4)
    applied_tick: np.ndarray  # (E,) tick at which each estimate reached the controller (-1: never)
    engine: dict[str, Any] | None
    wall_s: float
    camera: dict[str, Any] = field(default_factory=dict)

    @property
    def flown_ticks(self) -> int:
        return self.flight.k

    @property
    def stable(self) -> bool:
        return self.flight.divergence is None and self.flight.k >= self.flight.n

    def divergence(self) -> dict[str, Any] | None:
        if self.flight.divergence is None:
            return None
        tick, code = self.flight.divergence
        limits = {1: f"{self.config.max_tilt_deg} deg", 2: f"{self.config.max_distance_m} m", 3: "finite"}
        return {
            "time_s": tick * self.flight.dt,
            "after_switch_s": tick * self.flight.dt - self.config.switch_s,
            "reason": DIVERGENCE_REASONS[code],
            "limit": limits[code],
        }


class _ArrivalQueue:
    """Estimates waiting for their arrival tick (frame end + delay), in time order."""

    def __init__(self, delay_us: int, tick_us: int) -> None:
        self.delay_us, self.tick_us = delay_us, tick_us
        self.pending: list[tuple[int, np.ndarray]] = []
        self.t_end: list[int] = []
        self.values: list[np.ndarray] = []

    def add(self, estimates) -> None:
        for e in estimates:
            self.t_end.append(e.t_end_us)
            self.values.append(e.values)
            self.pending.append((-(-(e.t_end_us + self.delay_us) // self.tick_us), e.values))


def fly(
    stepper: Stepper | None,
    config: ClosedLoopConfig,
    model_options: dict[str, Any] | None = None,
    progress=None,
) -> FlightResult:
    """Fly the closed loop (module docstring). ``stepper`` may be None for ``estimator="fc"``;
    ``model_options`` (``resolution``, ``crop``) choose the simulated camera's pixel step and the crop."""
    from spiking_attitude.sim import CameraModel, EventCameraSimulator

    started = time.perf_counter()
    flight = LiveFlight(config)
    delay_us = round(config.delay_ms * 1000)
    queue = _ArrivalQueue(delay_us, flight.tick_us)
    if config.estimator == "fc":
        while flight.k < flight.n and flight.divergence is None:
            flight.advance(min(flight.n, flight.k + 1000), [])
            if progress is not None:
                progress(flight.k * flight.tick_us)
        empty = np.zeros(0, np.int64)
        return FlightResult(
            config, flight, empty, np.zeros((0, 4)), empty, None, time.perf_counter() - started
        )
    if stepper is None:
        raise InputError(None, "--checkpoint", "a network for estimator 'network'")
    from spiking_attitude.sim.camera import subsample_of

    options = model_options or {}
    camera = CameraModel(subsample=subsample_of(str(options.get("resolution", "half"))))
    crop = None if options.get("crop") is None else tuple(int(v) for v in options["crop"])
    engine = StreamingEngine(
        stepper,
        EngineConfig(
            window_us=config.period_us, event_budget=config.event_budget, burst_policy=config.burst_policy
        ),
        camera.width,
        camera.height,
        InputAdaptation(subsample=1, crop=crop),
    )
    sim = EventCameraSimulator(flight.world, camera, seed=int(config.seed))
    duration_us = flight.n * flight.tick_us
    camera_t = [0]

    class LivePoses:
        """The camera's pose table: flies the drone up to the latest time asked for (module docstring)."""

        def poses(self, times_us):
            t_max = float(np.max(times_us))
            if t_max > flight.k * flight.tick_us:
                queue.add(engine.advance_to(camera_t[0]))
                flight.advance(math.ceil(t_max / flight.tick_us), queue.pending)
                if progress is not None:
                    progress(flight.k * flight.tick_us)
                if flight.divergence is not None:
                    raise _Diverged
            return flight.poses(times_us)

    def stepped(span_us: int) -> None:
        camera_t[0] += span_us

    chunks = sim.run(
        None,
        duration_us,
        chunk_events=1,
        progress=stepped,
        step_boundary_us=config.period_us,
        pose_table=LivePoses(),
    )
    try:
        for chunk in chunks:
            queue.add(engine.push(chunk))
        queue.add(engine.finish(duration_us))
        flight.advance(flight.n, queue.pending)
    except _Diverged:
        pass
    applied = _applied_ticks(queue, flight)
    return FlightResult(
        config,
        flight,
        np.asarray(queue.t_end, dtype=np.int64),
        np.asarray(queue.values, dtype=np.float64).reshape(-1, 4),
        applied,
        engine.stats.report(),
        time.perf_counter() - started,
        camera={
            "renders": sim.stats.renders,
            "events": sim.stats.events,
            "resolution": [camera.width, camera.height],
        },
    )


def _applied_ticks(queue: _ArrivalQueue, flight: LiveFlight) -> np.ndarray:
    """When each estimate reached the controller: its arrival tick if flown past and on the network."""
    t_end = np.asarray(queue.t_end, dtype=np.int64)
    arrival = -(-(t_end + queue.delay_us) // flight.tick_us)
    flown = (arrival < flight.k) & (arrival >= flight.switch_tick)
    return np.where(flown, arrival, -1)


def config_dict(config: ClosedLoopConfig) -> dict[str, Any]:
    return asdict(config)
