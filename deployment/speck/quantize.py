"""Speck's number formats: 8-bit signed weights and biases, 16-bit thresholds, one scale per layer.

Per layer, one factor ``s`` multiplies weights, bias, threshold and lower bound before rounding
(sinabs ``discretize``): the largest ``s`` at which the weights and the bias fit 8 bits and the
threshold and lower bound fit 16 bits. A common factor leaves the neuron's dynamics unchanged (every
membrane potential is scaled by ``s``), so only the rounding changes the network.

``s = min(scale(weights, 8), scale(bias, 8), scale((min_v, threshold), 16))`` with
``scale(x, b) = (2^(b-1) - 1) / max(x)`` or ``2^(b-1) / |min(x)|`` whichever side binds, exactly
sinabs' ``determine_discretization_scale`` (tested to give the same integers).

The pitfall of sinabs' ``discretize``: a layer without a lower bound (``min_v_mem=None``) is given
``-2^15`` as its lower threshold in *float* units, which forces ``s <= 1`` and rounds every weight of
a typical layer (``|w| << 1``) to zero. Here a layer without a lower bound is scaled by its weights,
bias and threshold alone, and its lower bound becomes the chip's 16-bit floor ``-2^15`` in *integer*
units, which is what the chip does without a configured bound; the bridge to sinabs passes that
floor back as ``min_v_mem = -2^15 / s``. :func:`check_not_all_zero` names any layer whose weights all
round to zero.

Bias ticks. The chip adds a bias once per tick of its slow (leak) clock, not once per input frame
(sinabs' ``DynapcnnNetwork.to(..., slow_clk_frequency=HZ)`` sets that clock's rate). With one tick
per 5 ms frame the bias shares the weights' 8 bits at the same scale, and a layer whose biases are
much larger than its weights (the folded batch norms of a converted network: biases up to 120x the
largest weight) gets its scale from the bias, rounding most weights to 0 or +-1. With ``N`` ticks per
frame each tick adds ``bias / N``, so the bias stops binding the scale once ``N`` is large enough:
``s = min(scale(weights, 8), scale(bias / N, 8), scale((min_v, threshold), 16))``, the chip stores
``round(s * bias / N)`` and adds it ``N`` times a frame. One ``N`` serves the chip (the clock is
shared) and a larger one costs the precision of small biases; :func:`bias_ticks_for` (``"auto"``)
balances the two, and a choice measured on validation flights can be recorded with a checkpoint
(:func:`recorded_bias_ticks`). ``bias_ticks=1`` (the default of the functions here) is sinabs'
``discretize``.
The integer model adds ``N`` ticks' worth at each step, as sinabs' time-stepped simulation adds one
bias per step; on the chip the ticks are spread over the frame, between the input events (the same
"order of events inside a step" approximation as for the inputs themselves).

Quantization-aware fine-tuning: :func:`enable_fake_quantization` makes every ConvIF's weight, bias and
threshold pass through ``round(x * s) / s`` in the forward pass with a straight-through gradient
(``d round(x) / dx = 1``), with ``s`` recomputed from the current parameters at every step and treated
as a constant; :func:`disable_fake_quantization` bakes the rounded values into the parameters.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass

import torch
from torch import Tensor, nn
from torch.nn.utils import parametrize

from deployment.speck.extract import extract
from deployment.speck.graph import ChipGraph
from deployment.speck.hardware import STATE_BITS, WEIGHT_BITS
from spiking_attitude.errors import InputError

STATE_FLOOR = -(2 ** (STATE_BITS - 1))
MAX_BIAS_TICKS = 256
"""Largest number of bias ticks per 5 ms frame :func:`bias_ticks_for` picks (a 51.2 kHz slow clock).
Our bound, not the chip's: the slow clock's permitted range is not published in the sources we
checked (sinabs passes an integer rate in Hz to samna's ``set_slow_clk_rate``)."""


class QuantizationError(ValueError):
    """A layer cannot be quantized usefully (all its weights round to zero)."""


def discretization_scale(values: Tensor, bits: int) -> float:
    """The largest factor that maps ``values`` into signed ``bits`` (sinabs' rule; inf for all zeros).

    Computed in float32 as sinabs does, so that the integers are the ones sinabs would configure.
    """
    values = values.detach().to(torch.float32)
    low, high = -(2 ** (bits - 1)), 2 ** (bits - 1) - 1
    v_min, v_max = values.min(), values.max()
    if abs(v_min) <= abs(v_max) * abs(low / high):
        return math.inf if float(v_max) == 0 else float(abs(high / v_max))
    return float(abs(low / v_min))


def layer_scale(
    weight: Tensor, bias: Tensor | None, threshold: float, min_v: float | None, bias_ticks: int = 1
) -> float:
    """One scale for a layer's weights, bias per tick, threshold and lower bound (module docstring)."""
    scales = [discretization_scale(weight, WEIGHT_BITS), _state_scale(threshold, min_v)]
    if bias is not None:
        scales.append(discretization_scale(_per_tick(bias, bias_ticks), WEIGHT_BITS))
    return min(scales)


def _state_scale(threshold: float, min_v: float | None) -> float:
    thresholds = torch.tensor([threshold] if min_v is None else [min_v, threshold], dtype=torch.float32)
    return discretization_scale(thresholds, STATE_BITS)


def _per_tick(bias: Tensor, bias_ticks: int) -> Tensor:
    if isinstance(bias_ticks, bool) or not isinstance(bias_ticks, int) or bias_ticks < 1:
        raise ValueError(f"bias_ticks: expected a positive integer, got {bias_ticks!r}")
    bias = bias.detach().to(torch.float32)
    return bias if bias_ticks == 1 else bias / bias_ticks


def bias_ticks_for(graph: ChipGraph) -> int:
    """One number of bias ticks per frame for the whole chip (the clock is shared): the power of two
    up to ``MAX_BIAS_TICKS`` whose quantization leaves the most levels to the coarsest quantity, i.e.
    minimises, over the layers, the largest of ``1 / max|integer weight|`` and ``1 / max|integer bias
    per tick|`` (the smaller ``N`` on a tie).

    Design choice: more ticks free the weights of a layer whose bias binds its scale, but divide
    every layer's bias by ``N`` before rounding, so a layer with a small bias loses it (the shipped
    ``speck``'s c0 bias rounds to zero at 128 ticks); the rule balances the two without data. On the
    shipped ``speck`` it picks 8, and the 8-bit twin's validation attitude ratio is 0.494 at 8, 0.481
    at 16 (the recorded choice), 0.905 at 1 and 0.939 at 128 (float 0.484; docs/speck.md).
    """
    layers = [layer for layer in graph.layers if layer.neuron is not None and layer.weight is not None]
    if not any(layer.bias is not None and bool(layer.bias.detach().any()) for layer in layers):
        return 1
    best, best_error = 1, math.inf
    ticks = 1
    while ticks <= MAX_BIAS_TICKS:
        error = 0.0
        for layer in layers:
            q = quantize_layer(
                layer.name, layer.weight, layer.bias, layer.neuron.threshold, layer.neuron.min_v_mem, ticks
            )
            levels = [int(q.weight.abs().max())]
            if q.bias is not None and bool(layer.bias.detach().any()):
                levels.append(int(q.bias.abs().max()))
            error = max(error, *(math.inf if n == 0 else 1.0 / n for n in levels))
        if error < best_error:
            best, best_error = ticks, error
        ticks *= 2
    return best


@dataclass(frozen=True)
class QuantizedLayer:
    """A layer's integers as the chip stores them, and the scale that made them."""

    name: str
    scale: float
    weight: Tensor
    """int32 tensor (out, in, kh, kw) with values in [-128, 127]."""
    bias: Tensor | None
    """int32 per-channel bias added at each tick of the leak clock (``bias_ticks`` ticks a frame)."""
    threshold: int
    min_v_mem: int
    min_v_from_floor: bool
    """True when the float layer had no lower bound and the chip's 16-bit floor is used."""
    bias_ticks: int = 1

    @property
    def bias_per_step(self) -> Tensor | None:
        """What the bias adds over one 5 ms frame, in integer units."""
        return None if self.bias is None else self.bias * self.bias_ticks

    @property
    def zero_share(self) -> float:
        """Share of weights that round to zero."""
        return float((self.weight == 0).double().mean())


@dataclass(frozen=True)
class QuantizedGraph:
    graph: ChipGraph
    layers: list[QuantizedLayer]
    bias_ticks: int = 1
    """Ticks of the chip's leak clock per 5 ms frame (one clock for every layer)."""


def _round(values: Tensor, scale: float) -> Tensor:
    """``round(values * scale)`` in float32 (sinabs' arithmetic; ``scale`` is a float32 value)."""
    return torch.round(values.detach().to(torch.float32) * scale).to(torch.int32)


def quantize_layer(
    name: str,
    weight: Tensor,
    bias: Tensor | None,
    threshold: float,
    min_v: float | None,
    bias_ticks: int = 1,
) -> QuantizedLayer:
    scale = layer_scale(weight, bias, threshold, min_v, bias_ticks)
    if not math.isfinite(scale):
        raise QuantizationError(f"layer {name}: weights, bias and threshold are all zero")
    return QuantizedLayer(
        name=name,
        scale=scale,
        weight=_round(weight, scale),
        bias=None if bias is None else _round(_per_tick(bias, bias_ticks), scale),
        threshold=int(_round(torch.tensor(threshold), scale)),
        min_v_mem=STATE_FLOOR if min_v is None else int(_round(torch.tensor(min_v), scale)),
        min_v_from_floor=min_v is None,
        bias_ticks=bias_ticks,
    )


def resolve_bias_ticks(graph: ChipGraph, bias_ticks: int | str) -> int:
    """``"auto"`` -> :func:`bias_ticks_for`; a positive integer as given."""
    if bias_ticks == "auto":
        return bias_ticks_for(graph)
    if isinstance(bias_ticks, bool) or not isinstance(bias_ticks, int) or bias_ticks < 1:
        raise ValueError(f"bias_ticks: expected a positive integer or 'auto', got {bias_ticks!r}")
    return bias_ticks


def parse_bias_ticks(text: str, option: str = "--bias-ticks") -> int | str:
    """A command line's bias-ticks value: ``"auto"`` or a positive integer, else one clear error."""
    if text == "auto":
        return text
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise InputError(None, option, "a positive integer (ticks per 5 ms frame) or auto", text)
    return value


def recorded_bias_ticks(record: dict) -> int:
    """The bias ticks a checkpoint records for the chip (``deployment.speck.bias_ticks``), else 1."""
    value = ((record.get("deployment") or {}).get("speck") or {}).get("bias_ticks", 1)
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise InputError(
            record.get("_path"), "deployment.speck.bias_ticks", "a positive integer", repr(value)
        )
    return value


def quantize_graph(graph: ChipGraph, bias_ticks: int | str = 1) -> QuantizedGraph:
    """The integers of every layer of a (checked) chip graph, ``bias_ticks`` leak-clock ticks a frame."""
    for layer in graph.layers:
        if layer.neuron is None or layer.weight is None:
            raise QuantizationError(f"layer {layer.name}: no spiking neuron or no weights to quantize")
    ticks = resolve_bias_ticks(graph, bias_ticks)
    layers = [
        quantize_layer(
            layer.name, layer.weight, layer.bias, layer.neuron.threshold, layer.neuron.min_v_mem, ticks
        )
        for layer in graph.layers
    ]
    return QuantizedGraph(graph, layers, ticks)


def check_not_all_zero(quantized: QuantizedGraph) -> None:
    """:class:`QuantizationError` naming every layer whose weights all round to zero."""
    dead = [q for q in quantized.layers if not bool(q.weight.any())]
    if dead:
        details = "; ".join(f"{q.name} (scale {q.scale:.4g}, threshold {q.threshold})" for q in dead)
        raise QuantizationError(f"all weights round to zero in layer(s): {details}")


def quantization_report(quantized: QuantizedGraph) -> list[dict]:
    """Per layer: scale, integer threshold and bounds, weight range and share of zeros, as plain data."""
    rows = []
    for q in quantized.layers:
        rows.append(
            {
                "layer": q.name,
                "scale": q.scale,
                "threshold": q.threshold,
                "min_v_mem": q.min_v_mem,
                "min_v_from_floor": q.min_v_from_floor,
                "weight_min": int(q.weight.min()),
                "weight_max": int(q.weight.max()),
                "weight_zero_share": q.zero_share,
                "bias_min": None if q.bias is None else int(q.bias.min()),
                "bias_max": None if q.bias is None else int(q.bias.max()),
                "bias_ticks": q.bias_ticks,
            }
        )
    return rows


# ------------------------------------------------------------------------------- models in integers
def _conv_if_layers(model: nn.Module) -> list[tuple[str, nn.Module]]:
    import neuron_models as nm

    host = set(getattr(model, "host_modules", ()))
    return [
        (name, module)
        for name, module in model.named_modules()
        if isinstance(module, nm.ConvIF) and not any(name == h or name.startswith(h + ".") for h in host)
    ]


def integer_model(model: nn.Module, bias_ticks: int | str = 1) -> nn.Module:
    """A copy of ``model`` whose chip layers compute in the chip's integers.

    Weights, biases, thresholds and lower bounds are replaced by their quantized integers (kept as
    float tensors: every membrane potential is then an exact integer below 2^24), so the spikes are
    those of the chip up to the order of events inside a step. The bias of a step is ``bias_ticks``
    ticks' worth (``"auto"``: :func:`bias_ticks_for` of the model's chip graph). The host parts are
    unchanged: they see the same spike counts.
    """
    if bias_ticks == "auto":
        bias_ticks = bias_ticks_for(extract(model))
    integer = copy.deepcopy(model)
    disable_fake_quantization(integer)
    for name, layer in _conv_if_layers(integer):
        threshold = float(torch.as_tensor(layer.neuron.threshold).detach().max())
        min_v = layer.neuron.config.min_v
        q = quantize_layer(name, layer.conv.weight, layer.conv.bias, threshold, min_v, bias_ticks)
        with torch.no_grad():
            layer.conv.weight.copy_(q.weight.to(layer.conv.weight.dtype))
            if layer.conv.bias is not None:
                layer.conv.bias.copy_(q.bias_per_step.to(layer.conv.bias.dtype))
            layer.neuron.threshold.copy_(torch.full_like(layer.neuron.threshold, float(q.threshold)))
        layer.neuron.config = dataclasses.replace(layer.neuron.config, min_v=float(q.min_v_mem))
    return integer


# --------------------------------------------------------------------------- fake quantization (QAT)
def _raw(module: nn.Module, name: str) -> Tensor | None:
    """The stored tensor behind ``module.name``, without evaluating a parametrization on it."""
    if parametrize.is_parametrized(module, name):
        return module.parametrizations[name].original
    return getattr(module, name)


class _FakeQuantize(nn.Module):
    """``round(x * s) / s`` forward, identity gradient; ``s`` from the layer's current parameters."""

    def __init__(self, layer: nn.Module) -> None:
        super().__init__()
        object.__setattr__(self, "_layer", layer)  # a reference, not a submodule (no cycle)

    def _scale(self) -> float:
        layer = self._layer
        threshold = _raw(layer.neuron, "threshold")
        return layer_scale(
            _raw(layer.conv, "weight"),
            _raw(layer.conv, "bias"),
            float(threshold.detach().max()),
            layer.neuron.config.min_v,
        )

    def forward(self, x: Tensor) -> Tensor:
        with torch.no_grad():
            scale = self._scale()
            rounded = torch.round(x * scale) / scale
        return x + (rounded - x).detach()


def enable_fake_quantization(model: nn.Module) -> int:
    """Fake-quantize every chip layer (ConvIF) of ``model`` in place; returns the number of layers."""
    layers = _conv_if_layers(model)
    for _, layer in layers:
        targets = [(layer.conv, "weight")]
        if layer.conv.bias is not None:
            targets.append((layer.conv, "bias"))
        if isinstance(layer.neuron.threshold, Tensor):
            targets.append((layer.neuron, "threshold"))
        for module, tensor_name in targets:
            if not parametrize.is_parametrized(module, tensor_name):
                parametrize.register_parametrization(module, tensor_name, _FakeQuantize(layer), unsafe=True)
    return len(layers)


def disable_fake_quantization(model: nn.Module) -> None:
    """Remove the fake quantization, keeping the rounded values (they are what the chip gets)."""
    for _, layer in _conv_if_layers(model):
        for module, tensor_name in (
            (layer.conv, "weight"),
            (layer.conv, "bias"),
            (layer.neuron, "threshold"),
        ):
            if parametrize.is_parametrized(module, tensor_name):
                parametrize.remove_parametrizations(module, tensor_name, leave_parametrized=True)
