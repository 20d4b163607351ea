"""``to_sinabs(model) -> (network, input_shape)``: the chip part of a model as a sinabs network.

The result is an ``nn.Sequential`` of ``nn.Conv2d``, ``sinabs.layers.IAFSqueeze`` and
``sinabs.layers.SumPool2d``, the form ``sinabs.backend.dynapcnn.DynapcnnNetwork(network,
input_shape=input_shape)`` accepts, mapped and configured by sinabs (with the real samna installed);
``input_shape`` is (channels, height, width) of what the first core receives.

Neuron settings carried over: threshold (``spike_threshold``), lower bound (``min_v_mem``, which sinabs'
``discretize`` needs: with ``None`` it assumes -2^15 and every weight rounds to zero), multi-spike
output and subtract reset (sinabs' defaults, the chip's behaviour), and the convolution bias.

Design choices:
- Only ``sinabs`` and ``sinabs.layers`` are imported (they do not import samna), so the bridge works on
  any machine with the ``speck`` extra; building the ``DynapcnnNetwork`` is the caller's step.
- The host parts of the model (input map, readout) stay out: the network ends with the readout
  layer's spikes, which the chip sends out as events.
- ``quantized=True`` copies the integer weights, biases and thresholds of
  :func:`deployment.speck.quantize.quantize_graph`; sinabs' ``discretize`` then finds scale 1 and keeps
  them (tested), so what sinabs configures is exactly what our JSON lists. With ``bias_ticks`` N > 1
  the biases are the per-tick integers the chip stores; deploy with
  ``DynapcnnNetwork.to(device, slow_clk_frequency=200 * N)`` so that the chip adds them N times a
  frame (sinabs' own time-stepped simulation of such a network adds them once a step).
"""

from __future__ import annotations

import torch
from torch import nn

from deployment.speck.constraints import check, format_violations
from deployment.speck.extract import extract
from deployment.speck.graph import ChipGraph
from deployment.speck.quantize import STATE_FLOOR, layer_scale, quantize_graph


class SpeckIncompatible(ValueError):
    """The network breaks chip limits; ``violations`` lists them (one line each in the message)."""

    def __init__(self, violations: list) -> None:
        self.violations = violations
        super().__init__(f"{len(violations)} Speck violations:\n{format_violations(violations)}")


def _require_sinabs():
    try:
        import sinabs.layers as sl
    except ImportError as error:  # pragma: no cover - depends on the environment
        raise ImportError(
            "the sinabs bridge needs the 'speck' extra: pip install 'spiking-attitude[speck]'"
        ) from error
    return sl


def graph_to_sinabs(
    graph: ChipGraph, quantized: bool = False, bias_ticks: int | str = 1
) -> tuple[nn.Sequential, tuple[int, int, int]]:
    """A checked chain of chip layers as a sinabs ``nn.Sequential``."""
    sl = _require_sinabs()
    from sinabs.activation import MembraneSubtract, MultiSpike

    for index, layer in enumerate(graph.layers[:-1]):
        if layer.destinations != [index + 1]:
            raise ValueError(
                f"to_sinabs handles chains of layers; {layer.name} sends to {layer.destinations}"
            )
    if quantized:
        quantized_layers = quantize_graph(graph, bias_ticks).layers
    modules: list[nn.Module] = []
    for index, layer in enumerate(graph.layers):
        c_in = layer.in_shape[0]
        conv = nn.Conv2d(
            c_in,
            layer.out_channels,
            layer.kernel,
            stride=layer.stride,
            padding=layer.padding,
            bias=layer.bias is not None,
        )
        if quantized:
            q = quantized_layers[index]
            weight, bias = q.weight.to(torch.float32), None if q.bias is None else q.bias.to(torch.float32)
            threshold, min_v = float(q.threshold), float(q.min_v_mem)
        else:
            weight, bias = layer.weight, layer.bias
            threshold = layer.neuron.threshold
            min_v = layer.neuron.min_v_mem
            if min_v is None:  # the chip's 16-bit floor, not sinabs' -2^15 in float units (the pitfall)
                min_v = STATE_FLOOR / layer_scale(weight, bias, threshold, None)
        with torch.no_grad():
            conv.weight.copy_(weight.reshape(conv.weight.shape))
            if bias is not None:
                conv.bias.copy_(bias)
        spiking = sl.IAFSqueeze(
            batch_size=1,
            spike_threshold=torch.tensor(float(threshold)),
            min_v_mem=min_v,
            spike_fn=MultiSpike,
            reset_fn=MembraneSubtract(),
        )
        modules += [conv, spiking]
        if layer.pool != (1, 1):
            modules.append(sl.SumPool2d(layer.pool[0]))
    return nn.Sequential(*modules), tuple(graph.input_shape)  # type: ignore[return-value]


def to_sinabs(
    model: nn.Module, quantized: bool = False, bias_ticks: int | str = 1
) -> tuple[nn.Sequential, tuple[int, int, int]]:
    """The chip part of ``model`` as a sinabs network and its input shape; :class:`SpeckIncompatible`
    when the model breaks a chip limit."""
    graph = extract(model)
    violations = check(graph)
    if violations:
        raise SpeckIncompatible(violations)
    return graph_to_sinabs(graph, quantized=quantized, bias_ticks=bias_ticks)
