"""A per-layer firing-rate floor and ceiling, as a loss term injected through autograd.

``bound_rate(spikes, low, high, weight)`` returns ``spikes`` unchanged; in the backward pass it adds
the gradient of ``weight * (relu(low - r)^2 + relu(r - high)^2)`` with ``r = spikes.mean()`` (the
layer's mean spikes per neuron in this step), i.e. training then minimises the task loss plus that
term for every bounded layer and step, so no layer goes silent (``low``) or floods its core
(``high``): the practice of sinabs' firing-rate hooks and of Bonazzi et al. (CVPR-W 2024).

Design choices:
- **Injected, not returned.** The estimators' interface is ``forward(frames, state) -> (estimates,
  state)``, the same for every model and every consumer (training, evaluation, ONNX); returning
  rates would widen it for one training option, and keeping them in the module between calls would
  be hidden state. Adding the penalty's gradient where the spikes are made gives exactly the
  gradient of ``task loss + penalty`` (tested against autograd of the explicit sum) with neither.
  The logged loss is the task loss alone.
- Only when a gradient is recorded (training); under ``no_grad``, tracing and export it is absent.
"""

from __future__ import annotations

import torch
from torch import Tensor


class _RateBounds(torch.autograd.Function):
    @staticmethod
    def forward(ctx, spikes: Tensor, low: float, high: float, weight: float) -> Tensor:
        rate = float(spikes.detach().float().mean())
        excess = max(rate - high, 0.0) - max(low - rate, 0.0)
        ctx.grad_value = 2.0 * weight * excess / max(spikes.numel(), 1)
        return spikes.view_as(spikes)

    @staticmethod
    def backward(ctx, grad_output: Tensor):
        return grad_output + ctx.grad_value, None, None, None


def rate_penalty(spikes: Tensor, low: float, high: float, weight: float) -> Tensor:
    """The explicit term ``weight * (relu(low - r)^2 + relu(r - high)^2)``, ``r = spikes.mean()``."""
    rate = spikes.float().mean()
    return weight * (torch.relu(low - rate) ** 2 + torch.relu(rate - high) ** 2)


def bound_rate(spikes: Tensor, low: float, high: float, weight: float) -> Tensor:
    """``spikes``, with the rate penalty's gradient added in the backward pass (module docstring)."""
    if weight <= 0.0 or not torch.is_grad_enabled() or not spikes.requires_grad or torch.jit.is_tracing():
        return spikes
    return _RateBounds.apply(spikes, float(low), float(high), float(weight))
