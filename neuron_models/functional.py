"""Functional core: pure step functions over explicit, typed state.

Nothing here keeps state between calls: a step takes the input of one time step, the state of the
previous step and the parameters, and returns the output and the new state. Modules in
``neuron_models.layers`` and ``neuron_models.recurrent`` are thin wrappers that own the parameters.

Leaky integrate-and-fire (``lif_step``), per step, with ``s = 1 - beta`` if ``norm_input`` else 1:

- delayed reset (``delayed_reset=True``; event_flow, snntorch ``Leaky(reset_delay=True)``): the
  stored ``v`` is the potential before reset, and the reset of the spikes ``z[t-1]`` is applied in
  the next update::

      zero:      v[t] = beta * (v[t-1] * (1 - z[t-1])) + s * I[t]
      subtract:  v[t] = beta * v[t-1] + s * I[t] - z[t-1] * thr
      z[t] = H(v[t] - thr)

- immediate reset (``delayed_reset=False``; norse ``LIFBoxCell``, snntorch ``reset_delay=False``)::

      u = beta * v[t-1] + s * I[t];  z[t] = H(u - thr)
      zero:      v[t] = u * (1 - z[t])
      subtract:  v[t] = u - z[t] * thr

  With zero reset both timings give the same spikes (and the same ``v * (1 - z)``); with subtract
  reset they differ (delayed subtracts ``thr`` after the decay, immediate before it).
- ``detach_reset`` stops the gradient through the reset term (Zenke & Vogels 2021; snntorch always
  detaches its delayed reset, norse never does).
- ``H(x) = 1`` for ``x > 0`` strictly; its gradient is the configured surrogate evaluated at
  ``v - thr``, so a learnable threshold gets a gradient too.

Integrate-and-fire (``if_step``), the neuron Speck runs (sinabs ``IAFSqueeze``): no leak,
``v = v + I`` (a constant input, e.g. a convolution bias, is Speck's per-step drift), then
``multi`` spikes ``n = floor(v / thr)`` for ``v > 0`` (sinabs ``MultiSpike``) or ``single`` spikes
``n = [v >= thr]`` (sinabs ``SingleSpike``), reset by subtracting ``n * thr`` (or to zero), then the
lower bound ``v = max(v, min_v)`` if given. Note: the IF fires at ``v >= thr`` as sinabs does;
the LIF and the binary neuron fire at ``v > thr`` as snntorch and norse do.

Binary neuron (``threshold_step``): stateless ``H(x - thr)`` with a surrogate gradient; the encoder
activation of VisionSNN.

Parameter helpers: ``sigmoid_leak`` (event_flow: ``beta = sigmoid(p)``, always in (0, 1)),
``clamp_beta`` (snntorch: ``beta.clamp(0, 1)``) and ``positive_threshold``
(``thr.clamp_min(floor)``, event_flow's 0.01).

Design choices:
- State is a ``NamedTuple`` of tensors only, so it can be passed through ``torch.compile``, ONNX
  export and checkpoints without custom code; configuration is a frozen dataclass (data, hashable,
  constant under compilation); parameters are a ``NamedTuple`` of tensors computed by the module.
- Both reset timings are kept because the peers differ exactly there and the cross-checks must be
  able to reproduce each of them bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, NamedTuple

import torch
from torch import Tensor

from .surrogates import ArcTan, Exponential, Surrogate, heaviside

__all__ = [
    "IFConfig",
    "IFState",
    "LIFConfig",
    "LIFParameters",
    "LIFState",
    "clamp_beta",
    "if_step",
    "lif_step",
    "positive_threshold",
    "sigmoid_leak",
    "spike_count",
    "threshold_step",
]

ResetMode = Literal["zero", "subtract"]


# --------------------------------------------------------------------------------------------- LIF
class LIFState(NamedTuple):
    """State of a layer of LIF neurons: membrane potential ``v`` and the last step's spikes ``z``."""

    v: Tensor
    z: Tensor


class LIFParameters(NamedTuple):
    """LIF parameters, broadcastable to the state: leak factor ``beta`` in [0, 1], ``threshold`` > 0."""

    beta: Tensor
    threshold: Tensor


@dataclass(frozen=True)
class LIFConfig:
    """How a LIF neuron integrates, fires and resets (see the module docstring for the equations)."""

    reset: ResetMode = "zero"
    delayed_reset: bool = True
    detach_reset: bool = True
    norm_input: bool = True
    surrogate: Surrogate = field(default_factory=ArcTan)

    def __post_init__(self) -> None:
        if self.reset not in ("zero", "subtract"):
            raise ValueError(f"LIFConfig.reset must be 'zero' or 'subtract', got {self.reset!r}")
        if not isinstance(self.surrogate, Surrogate):
            raise ValueError(
                f"LIFConfig.surrogate must be a neuron_models.surrogates.Surrogate, got {self.surrogate!r}"
            )


DEFAULT_LIF = LIFConfig()


def _leaky_integrate(
    v: Tensor, current: Tensor, beta: Tensor, norm_input: bool, in_place: bool = False
) -> Tensor:
    """``beta * v + (1 - beta) * current`` (one ``lerp``) or ``beta * v + current`` (one ``addcmul``).

    ``in_place`` writes the result into ``current`` (same arithmetic, one allocation less).
    """
    if in_place:
        return current.lerp_(v, beta) if norm_input else current.addcmul_(beta, v)
    return torch.lerp(current, v, beta) if norm_input else torch.addcmul(current, beta, v)


def _lif_forward(
    current: Tensor,
    v_prev: Tensor,
    z_prev: Tensor,
    beta: Tensor,
    thr: Tensor,
    config: LIFConfig,
    reuse_current: bool = False,
    differentiable: bool = False,
):
    """The LIF update as fused ATen calls: returns (z, v).

    By default nothing is recorded for autograd: spikes are a plain Heaviside and the reset runs in
    place on our own temporaries; ``reuse_current`` writes the new potential into ``current``'s
    memory. ``differentiable=True`` runs the same ATen calls in the same order (so the same values
    to the bit) out of place, with the spikes through the surrogate and the reset detached as
    configured, so that autograd can differentiate it. That form is used where the
    ``autograd.Function`` must not be: under ``torch.jit`` tracing (``torch.onnx.export``), whose
    inlining of a Function maps its outputs in the order the inlined graph computes them, not in
    the order ``forward`` returns them, so ``(z, v)`` came out as ``(v, z)``.
    """
    norm = config.norm_input
    spike = config.surrogate.spike if differentiable else heaviside
    detach = differentiable and config.detach_reset  # (nothing to detach from without autograd)
    # Without autograd the reset runs in place on what is ours (a new tensor or the caller's scratch).
    reset = torch.addcmul if differentiable else Tensor.addcmul_
    if config.delayed_reset:
        z_reset = z_prev.detach() if detach else z_prev
        if config.reset == "zero":
            base = torch.addcmul(v_prev, v_prev, z_reset, value=-1.0)
            v = _leaky_integrate(base, current, beta, norm, reuse_current)
        else:
            v = _leaky_integrate(v_prev, current, beta, norm, reuse_current)
            v = reset(v, z_reset, thr, value=-1.0)
        return spike(v, thr), v
    u = _leaky_integrate(v_prev, current, beta, norm, reuse_current)
    z = spike(u, thr)
    z_reset = z.detach() if detach else z
    factors = (u, z_reset) if config.reset == "zero" else (z_reset, thr)  # u - u z, or u - z thr
    return z, reset(u, *factors, value=-1.0)


def _in_dtype(value: Tensor | float, dtype: torch.dtype, device: torch.device) -> Tensor:
    """``value`` as a tensor of ``dtype`` (unchanged when it already is one)."""
    if not isinstance(value, Tensor):
        return torch.as_tensor(value, dtype=dtype, device=device)
    return value if value.dtype == dtype else value.to(dtype)


def autograd_records(*tensors: Tensor | None) -> bool:
    """Whether autograd records an op on ``tensors``: grad mode on *and* one of them requires grad
    (as autograd decides), so frozen parameters take the allocation-free paths."""
    return torch.is_grad_enabled() and any(t is not None and t.requires_grad for t in tensors)


class _LIFStep(torch.autograd.Function):
    """One LIF update with a hand-written backward.

    Saves only the step's inputs (the current, the previous state, beta, the threshold) and
    recomputes the intermediates in backward: the previous state is saved by the previous step
    anyway, so a step adds one activation-sized tensor (the current) to autograd's memory, where
    the op-by-op graph keeps four. The backward is the derivative of the module docstring's
    equations, with the surrogate derivative at ``v - thr`` (checked against autograd through the
    written equations in tests/test_neuron_functional.py).
    """

    @staticmethod
    def forward(current, v_prev, z_prev, beta, thr, config):
        return _lif_forward(current, v_prev, z_prev, beta, thr, config)

    @staticmethod
    def setup_context(ctx, inputs, output) -> None:
        current, v_prev, z_prev, beta, thr, config = inputs
        ctx.save_for_backward(current, v_prev, z_prev, beta, thr)
        ctx.config = config

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad_z, grad_v):
        # Written pass by pass, in place on our own temporaries: on CPU at these sizes the cost is
        # memory traffic, so each avoided pass and allocation counts.
        current, v_prev, z_prev, beta, thr = ctx.saved_tensors
        c = ctx.config
        need_current, need_v, need_z, need_beta, need_thr, _ = ctx.needs_input_grad
        g_current = g_v_prev = g_z_prev = g_beta = g_thr = None
        if c.delayed_reset:
            zero = c.reset == "zero"
            base = torch.addcmul(v_prev, v_prev, z_prev, value=-1.0) if zero else v_prev
            v = _leaky_integrate(base, current, beta, c.norm_input)
            if not zero:
                v.addcmul_(z_prev, thr, value=-1.0)
            g = c.surrogate.derivative(v.sub_(thr)).mul_(grad_z)  # spike path, d z / d v
            if need_thr:
                g_thr = -g.sum_to_size(thr.shape)
            g.add_(grad_v)  # total gradient on v
            if need_thr and not zero:
                g_thr = g_thr - (g * z_prev).sum_to_size(thr.shape)
            if need_v:
                g_v_prev = g * beta if not zero else torch.addcmul(g, g, z_prev, value=-1.0).mul_(beta)
            if need_z and not c.detach_reset:
                g_z_prev = (g * v_prev).mul_(-beta) if zero else g * -thr
            if need_beta:  # d v / d beta = base - current (norm_input) or base
                g_beta = ((base - current).mul_(g) if c.norm_input else g * base).sum_to_size(beta.shape)
        else:
            u = _leaky_integrate(v_prev, current, beta, c.norm_input)
            fired = heaviside(u, thr)
            g_spike = (
                grad_z
                if c.detach_reset
                else torch.addcmul(grad_z, grad_v, u if c.reset == "zero" else thr, value=-1.0)
            )
            g_spike = c.surrogate.derivative(u - thr).mul_(g_spike)
            if need_thr:
                g_thr = -g_spike.sum_to_size(thr.shape)
                if c.reset == "subtract":
                    g_thr = g_thr - (grad_v * fired).sum_to_size(thr.shape)
            g = g_spike.add_(grad_v)  # total gradient on u: spike path + d v / d u
            if c.reset == "zero":
                g.addcmul_(grad_v, fired, value=-1.0)
            if need_v:
                g_v_prev = g * beta
            if need_beta:
                g_beta = ((v_prev - current).mul_(g) if c.norm_input else g * v_prev).sum_to_size(beta.shape)
        if need_current:
            g_current = g * (1.0 - beta) if c.norm_input else g
        return (
            None if g_current is None else g_current.sum_to_size(current.shape),
            None if g_v_prev is None else g_v_prev.sum_to_size(v_prev.shape),
            None if g_z_prev is None else g_z_prev.sum_to_size(z_prev.shape),
            g_beta,
            g_thr,
            None,
        )


def lif_step(
    current: Tensor,
    state: LIFState,
    params: LIFParameters,
    config: LIFConfig = DEFAULT_LIF,
    *,
    reuse_current: bool = False,
) -> tuple[Tensor, LIFState]:
    """One LIF update: input current of this step -> (spikes, new state).

    ``reuse_current=True`` hands ``current`` over as scratch memory: when autograd does not record
    the step, the new potential is written into it (a caller that made the current itself, such as
    ``RecurrentConvLIF``, saves an allocation per step); when it records, it is ignored.

    The update runs in the state's dtype: a current (or parameters) of another dtype is converted
    to ``state.v.dtype`` first. Under ``torch.autocast`` the convolution's current is bfloat16 or
    float16 while the membrane stays float32, so no rounding accumulates in the membrane, and the
    new state keeps the dtype it came in (``lerp`` itself refuses mixed dtypes).

    The values do not depend on how the step runs: with or without autograd, traced
    (``torch.jit``, ``torch.onnx.export``) or compiled, the same ATen calls compute the same
    numbers (tests/test_neuron_export.py); only the bookkeeping differs.

    Design choices:
    - Each line of the equations is one fused ATen call (``addcmul`` for ``a + b * c``, ``lerp``
      for ``(1 - beta) * I + beta * v``, a comparison written straight into a float tensor): three
      passes over the tensor instead of eight or nine, which keeps the neuron update small next to
      the convolutions on CPU.
    - With autograd, the step is one ``torch.autograd.Function`` (``_LIFStep``) that stores only
      its inputs, so training keeps less per step than the peers do. Under ``torch.jit`` tracing
      the step runs op by op instead (``_lif_forward(..., differentiable=True)``): the TorchScript
      ONNX exporter inlines a Function's forward and gets the order of its two outputs wrong.
    - Whether autograd records is decided as autograd does (grad mode on *and* an input that
      requires grad), so a model whose parameters are frozen takes the allocation-free path.
    Results equal the written equations to rounding, gradients included
    (tests/test_neuron_functional.py).
    """
    beta, thr = params
    v_prev, z_prev = state
    dtype = v_prev.dtype
    if current.dtype != dtype:
        current = current.to(dtype)  # a new tensor, ours to overwrite
        reuse_current = True
    beta = _in_dtype(beta, dtype, current.device)
    thr = _in_dtype(thr, dtype, current.device)
    if not autograd_records(current, v_prev, z_prev, beta, thr):
        z, v = _lif_forward(current, v_prev, z_prev, beta, thr, config, reuse_current)
    elif torch.jit.is_tracing():
        z, v = _lif_forward(current, v_prev, z_prev, beta, thr, config, differentiable=True)
    else:
        z, v = _LIFStep.apply(current, v_prev, z_prev, beta, thr, config)
    return z, LIFState(v, z)


# ---------------------------------------------------------------------------------------------- IF
class IFState(NamedTuple):
    """State of a layer of integrate-and-fire neurons: membrane potential ``v``."""

    v: Tensor


@dataclass(frozen=True)
class IFConfig:
    """How an IF neuron fires and resets: ``spike`` 'multi' (sinabs/Speck default) or 'single'."""

    spike: Literal["multi", "single"] = "multi"
    reset: ResetMode = "subtract"
    detach_reset: bool = False
    min_v: float | None = None
    surrogate: Surrogate = field(default_factory=Exponential)

    def __post_init__(self) -> None:
        if self.spike not in ("multi", "single"):
            raise ValueError(f"IFConfig.spike must be 'multi' or 'single', got {self.spike!r}")
        if self.reset not in ("zero", "subtract"):
            raise ValueError(f"IFConfig.reset must be 'zero' or 'subtract', got {self.reset!r}")
        if not isinstance(self.surrogate, Surrogate):
            raise ValueError(
                f"IFConfig.surrogate must be a neuron_models.surrogates.Surrogate, got {self.surrogate!r}"
            )


DEFAULT_IF = IFConfig()


class _SpikeCount(torch.autograd.Function):
    """Spike counts from (v, thr) forward; surrogate derivative at ``x = v - thr`` backward."""

    @staticmethod
    def forward(x: Tensor, v: Tensor, thr: Tensor, multi: bool, surrogate: Surrogate) -> Tensor:
        return _count(v, thr, multi)

    @staticmethod
    def setup_context(ctx, inputs, output) -> None:
        x, _, thr, _, surrogate = inputs
        ctx.save_for_backward(x, thr)
        ctx.surrogate = surrogate

    @staticmethod
    def backward(ctx, grad_output: Tensor):
        x, thr = ctx.saved_tensors
        return grad_output * ctx.surrogate.derivative_at(x, thr), None, None, None, None


def _count(v: Tensor, thr: Tensor, multi: bool) -> Tensor:
    if multi:  # sinabs MultiSpike: (v > 0) * trunc(v / thr)
        return heaviside(v) * torch.div(v, thr, rounding_mode="trunc")
    return 1.0 - heaviside(thr - v)  # sinabs SingleSpike: v - thr >= 0


def spike_count(v: Tensor, threshold: Tensor, multi: bool, surrogate: Surrogate) -> Tensor:
    """Spikes of IF neurons at potential ``v`` (counts if ``multi``), with a surrogate gradient."""
    if torch.is_grad_enabled() and (v.requires_grad or threshold.requires_grad):
        return _SpikeCount.apply(v - threshold, v.detach(), threshold.detach(), multi, surrogate)
    return _count(v, threshold, multi)


def if_step(
    current: Tensor, state: IFState, threshold: Tensor, config: IFConfig = DEFAULT_IF
) -> tuple[Tensor, IFState]:
    """One IF update (no leak): input current -> (spikes or spike counts, new state)."""
    v = state.v + current
    n = spike_count(v, threshold, config.spike == "multi", config.surrogate)
    r = n.detach() if config.detach_reset else n
    v = torch.addcmul(v, r, threshold, value=-1.0) if config.reset == "subtract" else v * (n == 0).to(v.dtype)
    if config.min_v is not None:  # sinabs' form (not clamp_min), so that we match it to the last bit
        v = torch.relu(v - config.min_v) + config.min_v
    return n, IFState(v)


# ------------------------------------------------------------------------------------------ binary
def threshold_step(x: Tensor, threshold: Tensor, surrogate: Surrogate) -> Tensor:
    """Stateless binary neuron: ``H(x - threshold)`` with the surrogate gradient."""
    return surrogate.spike(x, threshold)


# ------------------------------------------------------------------------------ parameter helpers
def sigmoid_leak(leak_parameter: Tensor) -> Tensor:
    """event_flow's leak: ``beta = sigmoid(p)``, always strictly inside (0, 1)."""
    return torch.sigmoid(leak_parameter)


def clamp_beta(beta: Tensor) -> Tensor:
    """snntorch's leak: ``beta.clamp(0, 1)``."""
    return beta.clamp(0.0, 1.0)


def positive_threshold(threshold: Tensor, floor: float | None) -> Tensor:
    """Keep a learnable threshold positive: ``threshold.clamp_min(floor)`` (event_flow: 0.01)."""
    return threshold if floor is None else threshold.clamp_min(floor)
