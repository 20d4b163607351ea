"""Closed loop and streaming runtime: the network in place of the IMU.

- :mod:`~spiking_attitude.control.engine`: :class:`StreamingEngine`, event batches in time order to one
  estimate per frame (torch or onnxruntime), with latency per stage, missed deadlines and a burst policy.
- :mod:`~spiking_attitude.control.sources`: a recording replayed (any format), the simulator, a live
  camera or network stream through dv-processing.
- :mod:`~spiking_attitude.control.estimate`: estimates for an unlabeled recording (``spiking-attitude
  estimate``), with the geometry check or adaptation and the IMU gyro comparison.
- :mod:`~spiking_attitude.control.closed_loop`: the simulator flown on the network's roll, pitch, p, q
  (``spiking-attitude fly``).
- :mod:`~spiking_attitude.control.px4`: estimates as the fields a PX4 flight controller takes.
"""

from spiking_attitude.control.engine import (
    BURST_POLICIES,
    EngineConfig,
    EngineEstimate,
    EngineStats,
    InputAdaptation,
    RunnerStepper,
    StreamingEngine,
    TorchStepper,
    apply_event_budget,
    percentiles_ms,
)

__all__ = [
    "BURST_POLICIES",
    "EngineConfig",
    "EngineEstimate",
    "EngineStats",
    "InputAdaptation",
    "RunnerStepper",
    "StreamingEngine",
    "TorchStepper",
    "apply_event_budget",
    "percentiles_ms",
]
