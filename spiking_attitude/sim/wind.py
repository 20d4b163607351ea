"""Wind: mean wind, Ornstein-Uhlenbeck turbulence and discrete (1 - cos) gusts, drawn for a whole flight.

Design choices:
- The quadrotor sees wind through the drag of its air-relative velocity, so a gust is a force
  disturbance of ``m D w`` (about 0.3 N per m/s here) that the position loop has to reject, and it tilts
  the vehicle the way a real gust does. Rotor-inflow and torque effects of wind are left out.
- The series is drawn vectorised before the flight from its own seeded generator; the flight loop only
  reads it. Turbulence is a first-order Gauss-Markov process per axis (the low-order end of the Dryden
  model); gusts are the discrete ``1 - cos`` shape of the airworthiness standards.
- ``scale`` multiplies every speed, so a scene can make an indoor hall calm and an outdoor field windy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from spiking_attitude.sim.filters import first_order_recursion


@dataclass(frozen=True)
class WindConfig:
    """Defaults: an indoor hall (ventilation, doors, the vehicle's own recirculation); a scene outdoors
    scales them up (``FlightEnvelope.wind_scale`` of 2-4: gusts of 1-6 m/s)."""

    mean_speed: float = 0.0  # m/s, horizontal, random direction
    turbulence_sigma: float = 0.15  # m/s per horizontal axis (vertical: half)
    turbulence_time_constant: float = 1.5  # s
    gust_rate: float = 0.05  # gusts per second (Poisson)
    gust_speed: tuple[float, float] = (0.3, 1.5)  # m/s peak, uniform
    gust_duration: tuple[float, float] = (0.5, 2.5)  # s, uniform


def wind_series(config: WindConfig, n: int, dt: float, rng: np.random.Generator, scale: float = 1.0):
    """World-frame (NED) wind velocity ``(n, 3)`` [m/s] sampled every ``dt`` seconds."""
    out = np.zeros((n, 3))
    if scale <= 0 or n == 0:
        return out
    direction = rng.uniform(0, 2 * np.pi)
    out[:, 0] += config.mean_speed * math.cos(direction)
    out[:, 1] += config.mean_speed * math.sin(direction)
    # Gauss-Markov turbulence, exact discretisation, computed by a linear filter over white noise
    if config.turbulence_sigma > 0:
        a = math.exp(-dt / config.turbulence_time_constant)
        sig = np.array([1.0, 1.0, 0.5]) * config.turbulence_sigma
        white = rng.standard_normal((n, 3)) * sig * math.sqrt(1 - a * a)
        white[0] = rng.standard_normal(3) * sig  # start in the stationary distribution
        out += first_order_recursion(white, a, 1.0, np.zeros(3))
    duration = n * dt
    n_gusts = rng.poisson(config.gust_rate * duration)
    t = np.arange(n) * dt
    for _ in range(n_gusts):
        start = rng.uniform(0, duration)
        length = rng.uniform(*config.gust_duration)
        speed = rng.uniform(*config.gust_speed)
        heading = rng.uniform(0, 2 * np.pi)
        dvec = np.array([math.cos(heading), math.sin(heading), rng.uniform(-0.2, 0.2)])
        inside = (t >= start) & (t < start + length)
        shape = 0.5 * (1 - np.cos(2 * np.pi * (t[inside] - start) / length))
        out[inside] += speed * shape[:, None] * dvec
    return out * scale
