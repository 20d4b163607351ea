"""Surrogate gradients: a Heaviside step forward, a smooth derivative backward.

Every surrogate is a small frozen dataclass holding its shape parameter. Calling it on ``x`` (the
membrane potential minus the threshold) returns spikes ``H(x)`` with ``H(x) = 1`` for ``x > 0``
strictly, as snntorch and norse do; its backward pass multiplies the incoming gradient by
``derivative(x)``. ``derivative`` is public so that tests and plots can check the formula.

=================  ===========================================  =======================================
surrogate          d spike / d x                                  source and default
=================  ===========================================  =======================================
``ArcTan``         ``height / (1 + width * x**2)``                event_flow ``arctanspike`` (width 10)
``FastSigmoid``    ``1 / (1 + slope * |x|)**2``                   snntorch ``fast_sigmoid`` (slope 25)
``SuperSpike``     ``1 / (1 + alpha * |x|)**2``                   Zenke & Ganguli 2018 (alpha 100)
``Triangle``       ``height * max(0, 1 - |x| / width)``           Bellec et al. 2020 (width 1)
``StraightThrough`` ``1`` where ``|x| <= width``, else 0          snntorch ``straight_through_estimator``
``Exponential``    ``height / width * exp(-|x| / width)``         sinabs ``SingleExponential`` (width 0.5)
``PeriodicExp...`` ``height * exp(-|p(v)| / width)``, see below   sinabs ``PeriodicExponential`` (0.5)
=================  ===========================================  =======================================

``PeriodicExponential`` is the one surrogate that needs the threshold as well as ``x = v - thr``
(``derivative_at(x, threshold)``): below the threshold ``p = v - thr``, above it ``p`` is twice the distance
of ``v`` to the nearest multiple of the threshold (in ``[-thr, thr)``), so a multi-spike neuron gets a
gradient peak at every count step (sinabs issues 55, 73: a single exponential vanishes once a neuron
fires more than once a step). It matches sinabs 3.1.3's ``PeriodicExponential`` (tested).

Relations to the peers (each checked in tests/test_neuron_surrogates.py):

- snntorch ``atan(alpha)`` is ``ArcTan.snntorch(alpha)``, i.e. ``width = (pi * alpha / 2)**2``,
  ``height = alpha / 2``.
- norse 1.1 ``SuperSpike`` ignores its ``alpha`` and always computes ``1 / (1 + |x|)**2``, which is
  ``SuperSpike(alpha=1.0)`` here; our ``SuperSpike`` honours ``alpha``. It is the same function as
  ``FastSigmoid`` (snntorch's fast sigmoid is Zenke's SuperSpike); both names exist because both are
  used in the literature, with their own defaults.
- norse ``triangle_fn(x, alpha)`` is ``Triangle(width=1.0, height=alpha)``; event_flow
  ``trianglespike(width=w)`` is ``Triangle(width=1/w)``. snntorch's ``triangular`` is not a triangle
  (it returns ``+threshold`` below and ``-threshold`` above zero) and has no counterpart here.
- sinabs ``SingleExponential(grad_width=g)`` at threshold ``t`` is ``Exponential(width=g * t)``.
- DESIGN.md writes the event_flow arctan as ``1 / (1 + (10 x)**2)``; the event_flow code
  (``models/spiking_util.py``) computes ``1 / (1 + 10 * x * x)``, which is ``ArcTan(width=10)``;
  ``ArcTan(width=100)`` gives the ``(10 x)**2`` form.

Design choices:
- One ``torch.autograd.Function`` for all surrogates, with the dataclass carried on the context: the
  forward is a single comparison (no transcendental function evaluated when no gradient is needed),
  and the backward saves one tensor. torch.compile traces it without a graph break.
- Without autograd (``torch.no_grad``, ``inference_mode`` or inputs that need no gradient) the
  autograd machinery is skipped altogether: the step is a plain comparison.
- ``spike(v, threshold)`` fuses the subtraction into the spike function (see ``_ThresholdSpike``);
  neurons use it, ``__call__(x)`` is the same function of ``x = v - threshold``.
- ``derivative`` works in place on its first temporary (never on ``x``): on CPU the backward pass
  of a spiking layer is bound by memory traffic, and a chain of in-place passes over one buffer
  stays in cache.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

__all__ = [
    "ArcTan",
    "Exponential",
    "FastSigmoid",
    "PeriodicExponential",
    "StraightThrough",
    "SuperSpike",
    "Surrogate",
    "Triangle",
    "by_name",
    "heaviside",
]


def heaviside(x: Tensor, threshold: Tensor | float = 0.0) -> Tensor:
    """``1`` where ``x > threshold`` (strictly), else ``0``, in ``x``'s dtype; no gradient.

    Design choice: in eager mode the comparison writes floats straight into a new tensor
    (``torch.gt(..., out=float)``), about ten times faster on CPU than ``(x > t).to(dtype)``, which
    makes a bool tensor and converts it; under ``torch.compile`` the plain form is used (fused anyway),
    and under tracing (``torch.onnx.export``), whose ONNX symbolic for ``gt`` takes no ``out``.
    """
    if torch.compiler.is_compiling() or torch.jit.is_tracing():
        return (x > threshold).to(x.dtype)
    return torch.gt(x, threshold, out=x.new_empty(0))  # the op sizes its (empty) output itself


class _SurrogateSpike(torch.autograd.Function):
    """Heaviside forward; backward multiplies by ``surrogate.derivative(x)``."""

    @staticmethod
    def forward(x: Tensor, surrogate: Surrogate) -> Tensor:
        return heaviside(x)

    @staticmethod
    def setup_context(ctx, inputs, output) -> None:
        x, surrogate = inputs
        ctx.save_for_backward(x)
        ctx.surrogate = surrogate

    @staticmethod
    def backward(ctx, grad_output: Tensor):
        (x,) = ctx.saved_tensors
        return grad_output * ctx.surrogate.derivative(x), None


class _ThresholdSpike(torch.autograd.Function):
    """``H(v - threshold)`` forward; backward ``surrogate.derivative(v - threshold)`` for both inputs.

    Saves ``v`` and ``threshold`` rather than their difference: ``v`` is the neuron's new state,
    kept alive anyway, so a step stores one activation-sized tensor less for backward.
    """

    @staticmethod
    def forward(v: Tensor, threshold: Tensor, surrogate: Surrogate) -> Tensor:
        return heaviside(v, threshold)

    @staticmethod
    def setup_context(ctx, inputs, output) -> None:
        v, threshold, surrogate = inputs
        ctx.save_for_backward(v, threshold)
        ctx.surrogate = surrogate

    @staticmethod
    def backward(ctx, grad_output: Tensor):
        v, threshold = ctx.saved_tensors
        grad = grad_output * ctx.surrogate.derivative(v - threshold)
        grad_v = grad.sum_to_size(v.shape) if ctx.needs_input_grad[0] else None
        grad_threshold = -grad.sum_to_size(threshold.shape) if ctx.needs_input_grad[1] else None
        return grad_v, grad_threshold, None


@dataclass(frozen=True)
class Surrogate:
    """Base class: subclasses define ``derivative(x)``; calling the object gives spikes."""

    def derivative(self, x: Tensor) -> Tensor:  # pragma: no cover - abstract
        raise NotImplementedError

    def derivative_at(self, x: Tensor, threshold: Tensor) -> Tensor:
        """The derivative where the threshold matters too (multi-spike neurons); most ignore it."""
        return self.derivative(x)

    def __call__(self, x: Tensor) -> Tensor:
        """``H(x)`` whose gradient is ``derivative(x)``."""
        if torch.is_grad_enabled() and x.requires_grad:
            return _SurrogateSpike.apply(x, self)
        return heaviside(x)

    def spike(self, v: Tensor, threshold: Tensor) -> Tensor:
        """``H(v - threshold)`` with this surrogate, as one fused step (gradients for both)."""
        if torch.is_grad_enabled() and (v.requires_grad or threshold.requires_grad):
            return _ThresholdSpike.apply(v, threshold, self)
        return heaviside(v, threshold)


@dataclass(frozen=True)
class ArcTan(Surrogate):
    """Derivative of an arctan: ``height / (1 + width * x**2)`` (event_flow's form and default).

    ``width`` sets how narrow the peak is; ``height`` its value at ``x = 0``.
    """

    width: float = 10.0
    height: float = 1.0

    def derivative(self, x: Tensor) -> Tensor:
        d = x.square().mul_(self.width).add_(1.0).reciprocal_()
        return d if self.height == 1.0 else d.mul_(self.height)

    @classmethod
    def snntorch(cls, alpha: float = 2.0) -> ArcTan:
        """snntorch's ``surrogate.atan(alpha)``: ``alpha/2 / (1 + (pi/2 * alpha * x)**2)``."""
        return cls(width=(math.pi / 2.0 * alpha) ** 2, height=alpha / 2.0)


@dataclass(frozen=True)
class FastSigmoid(Surrogate):
    """Derivative of the fast sigmoid ``x / (1 + slope |x|)``: ``1 / (1 + slope |x|)**2`` (snntorch)."""

    slope: float = 25.0

    def derivative(self, x: Tensor) -> Tensor:
        return x.abs().mul_(self.slope).add_(1.0).square_().reciprocal_()


@dataclass(frozen=True)
class SuperSpike(Surrogate):
    """SuperSpike (Zenke & Ganguli 2018): ``1 / (1 + alpha |x|)**2``, with ``alpha`` honoured.

    norse 1.1 computes this with ``alpha = 1`` whatever alpha it is given.
    """

    alpha: float = 100.0

    def derivative(self, x: Tensor) -> Tensor:
        return x.abs().mul_(self.alpha).add_(1.0).square_().reciprocal_()


@dataclass(frozen=True)
class Triangle(Surrogate):
    """Triangle of half-width ``width`` and peak ``height``: ``height * max(0, 1 - |x| / width)``."""

    width: float = 1.0
    height: float = 1.0

    def derivative(self, x: Tensor) -> Tensor:
        return x.abs().mul_(-self.height / self.width).add_(self.height).clamp_(min=0.0)


@dataclass(frozen=True)
class StraightThrough(Surrogate):
    """Straight-through estimator: gradient 1 where ``|x| <= width`` (all of it by default, as snntorch)."""

    width: float = math.inf

    def derivative(self, x: Tensor) -> Tensor:
        if math.isinf(self.width):
            return torch.ones_like(x)
        return (x.abs() <= self.width).to(x.dtype)


@dataclass(frozen=True)
class Exponential(Surrogate):
    """Single exponential (Shrestha & Orchard 2018; sinabs' default): ``height/width * exp(-|x|/width)``."""

    width: float = 0.5
    height: float = 1.0

    def derivative(self, x: Tensor) -> Tensor:
        return x.abs().mul_(-1.0 / self.width).exp_().mul_(self.height / self.width)


@dataclass(frozen=True)
class PeriodicExponential(Surrogate):
    """sinabs' ``PeriodicExponential`` (Weidel & Sheik 2021) for multi-spike neurons.

    ``derivative_at(x, thr)`` with ``v = x + thr``: ``height * exp(-|p| / width)`` where ``p = v - thr``
    below the threshold and ``p = thr * (2 * frac(v / thr - 1/2) - 1)`` at or above it, a peak at every
    multiple of the threshold. ``width`` is absolute, as in sinabs (not scaled by the threshold).
    ``derivative(x)`` alone assumes a threshold of 1.
    """

    width: float = 0.5
    height: float = 1.0

    def derivative(self, x: Tensor) -> Tensor:
        return self.derivative_at(x, torch.ones((), dtype=x.dtype, device=x.device))

    def derivative_at(self, x: Tensor, threshold: Tensor) -> Tensor:
        v = x + threshold
        normalised = v / threshold - 0.5
        periodic = threshold * (2.0 * (normalised - torch.floor(normalised)) - 1.0)
        folded = torch.where(v < threshold, x, periodic)
        return folded.abs_().mul_(-1.0 / self.width).exp_().mul_(self.height)


_BY_NAME: dict[str, type[Surrogate]] = {
    "arctan": ArcTan,
    "fast_sigmoid": FastSigmoid,
    "superspike": SuperSpike,
    "triangle": Triangle,
    "straight_through": StraightThrough,
    "exponential": Exponential,
    "periodic_exponential": PeriodicExponential,
}


def by_name(name: str, **parameters: float) -> Surrogate:
    """Build a surrogate from configuration data, e.g. ``by_name("arctan", width=10.0)``.

    Raises ``ValueError`` naming the known surrogates when ``name`` is unknown.
    """
    try:
        cls = _BY_NAME[name]
    except KeyError:
        raise ValueError(f"unknown surrogate {name!r}; expected one of {sorted(_BY_NAME)}") from None
    return cls(**parameters)
