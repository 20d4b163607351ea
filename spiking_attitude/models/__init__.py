"""Estimators: event frames -> roll, pitch [rad], roll rate, pitch rate [rad/s].

``build(name, **options)`` makes a registered variant, ``available()`` lists them::

    from spiking_attitude import models
    model = models.build("vision", resolution="half", crop=None)
    state = model.initial_state(batch_size=1)
    estimate, state = model.step(frame, state)      # frame (1, 2, 240, 320) of ON/OFF counts

Importing this package registers the paper's variants (``vision``, ``vision_motor``, ``vision_gyro``,
``vision_ff``, ``vision_snn``); other modules register theirs with ``@models.register(name)``.
"""

# Importing the variant modules registers their builders.
from spiking_attitude.models import speck, speck_hybrid, vision, vision_snn  # noqa: F401
from spiking_attitude.models.estimator import RecurrentEstimator
from spiking_attitude.models.inputs import RESOLUTIONS, frame_size
from spiking_attitude.models.registry import (
    ModelSpec,
    available,
    build,
    build_from_spec,
    count_parameters,
    default_options,
    register,
    same_model,
)
from spiking_attitude.models.streaming import StreamingEstimator

__all__ = [
    "RESOLUTIONS",
    "ModelSpec",
    "RecurrentEstimator",
    "StreamingEstimator",
    "available",
    "build",
    "build_from_spec",
    "count_parameters",
    "default_options",
    "frame_size",
    "register",
    "same_model",
]
