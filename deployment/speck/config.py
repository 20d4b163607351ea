"""The chip configuration: a documented JSON always, and samna's configuration object with the real samna.

The JSON holds what a ``samna.speck2f.configuration.SpeckConfiguration`` holds for the network, with
samna's field names as sinabs writes them (``ConfigBuilder.get_dynapcnn_layer_config_dict``; the test
suite compares the two field by field), plus what the host needs:

``format``, ``version``
    ``"spiking-attitude/speck-config"``, 1.
``device``
    ``"speck2f"`` (the Speck 2f development kit, sinabs' default device).
``input``
    where the events come from: ``source`` (``"host"``: the host sends one ``Spike`` event per counted
    event, ``layer`` = the entry core, ``feature`` = polarity 0 ON / 1 OFF, ``x``, ``y``), ``shape``
    (channels, height, width) at the entry core, ``cores`` (entry cores) and ``host_map`` (the
    pooling, crop and padding the host applies to the camera frames first).
``dvs_layer``
    the chip's own DVS is not used: ``pass_sensor_events`` is false.
``cnn_layers``
    one entry per used core, in network order: ``name`` (module path), ``core``, ``dimensions``
    (``input_shape``/``output_shape`` with ``feature_count`` and ``size`` ``x``/``y``, ``padding``,
    ``stride``, ``kernel_size``), ``weights`` (integers, indexed ``[out][in][x][y]``, samna's order:
    the torch kernel transposed in its last two axes), ``biases`` (integers), ``leak_enable`` (biases
    in use), ``threshold_high``, ``threshold_low`` (16-bit integers), ``return_to_zero`` (false:
    subtract reset), ``monitor_enable`` (true for the readout layer), ``neurons_initial_value`` (0:
    every membrane starts at zero), ``destinations`` (``layer`` = destination core, ``enable``,
    ``pooling``), and ``scale`` (float units x scale = integers) and ``memory`` (words used).
``clock``
    the biases are added once per tick of the chip's slow (leak) clock: ``bias_ticks_per_frame`` ticks
    per 5 ms frame, ``leak_clock_period_s`` = 5 ms / that, ``slow_clk_frequency_hz`` = 200 x that
    (sinabs' ``DynapcnnNetwork.to(..., slow_clk_frequency=...)``; see ``deployment.speck.quantize``).
``readout``
    the exit cores whose spikes are monitored, the number of readout neurons, and the host decoder
    (filter decays and the linear map to roll, pitch [rad], roll rate, pitch rate [rad/s]).
``memory_report``
    per core: the layer, kernel/neuron words and bias entries used against the core's capacity.
``quantization``
    per layer: scale, integer threshold and bounds, weight range, share of zero weights.

Design choice: the JSON is built from our own graph and quantization, not from samna, so it exists
on every machine; with the real samna :func:`samna_configuration` builds the object through sinabs
with the same core assignment, and samna's own validation checks it.
"""

from __future__ import annotations

import math
from typing import Any

import torch
from torch import nn

from deployment.speck.graph import ChipGraph
from deployment.speck.mapping import memory_report
from deployment.speck.quantize import QuantizedGraph

FORMAT = "spiking-attitude/speck-config"
VERSION = 1
DEVICE = "speck2f"
FRAME_PERIOD_S = 0.005


def _xy(pair: tuple[int, int]) -> dict[str, int]:
    """(height, width) as samna's {x, y}."""
    return {"x": int(pair[1]), "y": int(pair[0])}


def layer_config(graph: ChipGraph, quantized: QuantizedGraph, index: int, cores: list[int]) -> dict[str, Any]:
    layer, q = graph.layers[index], quantized.layers[index]
    c_in, h_in, w_in = layer.in_shape
    f, h, w = layer.neuron_shape
    weights = q.weight.transpose(2, 3)  # samna indexes kernels [x][y]
    biases = q.bias if q.bias is not None else torch.zeros(layer.out_channels, dtype=torch.int32)
    destinations = [
        {"layer": cores[d], "enable": True, "pooling": int(layer.pool[0])} for d in layer.destinations
    ]
    memory = layer.memory
    return {
        "name": layer.name,
        "core": cores[index],
        "dimensions": {
            "input_shape": {"size": {"x": w_in, "y": h_in}, "feature_count": c_in},
            "output_shape": {"size": {"x": w, "y": h}, "feature_count": f},
            "padding": _xy(layer.padding),
            "stride": _xy(layer.stride),
            "kernel_size": int(layer.kernel[0]),
        },
        "weights": weights.tolist(),
        "biases": biases.tolist(),
        "leak_enable": bool(biases.bool().any()),
        "threshold_high": q.threshold,
        "threshold_low": q.min_v_mem,
        "return_to_zero": layer.neuron.reset == "zero",
        "monitor_enable": not layer.destinations,
        "neurons_initial_value": 0,
        "destinations": destinations,
        "scale": q.scale,
        "memory": {"kernel": memory.kernel, "neuron": memory.neuron, "bias": memory.bias},
    }


def _host_map(model: nn.Module) -> dict[str, Any] | None:
    input_map = getattr(model, "input_map", None)
    if input_map is None:
        return None
    width_share, height_share = input_map.field_of_view()
    return {
        "frame_shape": list(model.input_shape),
        "sum_pooling": input_map.pool,
        "crop": {
            "top": input_map.crop_top,
            "left": input_map.crop_left,
            "height": input_map.crop_hw[0],
            "width": input_map.crop_hw[1],
        },
        "zero_padding": dict(zip(("left", "right", "top", "bottom"), input_map.padding)),
        "field_of_view": {"width": width_share, "height": height_share},
    }


def _host_decoder(model: nn.Module) -> dict[str, Any] | None:
    readout = getattr(model, "readout", None)
    if readout is None:
        return None
    decay = None if readout.decay_logit is None else torch.sigmoid(readout.decay_logit).detach().tolist()
    return {
        "filter": "trace = decay * trace + (1 - decay) * counts, per readout neuron, every 5 ms"
        if decay
        else None,
        "decay": decay,
        "weight": readout.linear.weight.detach().tolist(),
        "bias": readout.linear.bias.detach().tolist(),
        "outputs": ["roll [rad]", "pitch [rad]", "roll rate [rad/s]", "pitch rate [rad/s]"],
    }


def chip_config(
    graph: ChipGraph,
    quantized: QuantizedGraph,
    cores: list[int],
    model: nn.Module | None = None,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The documented JSON configuration (plain data) of a checked, quantized graph."""
    from deployment.speck.quantize import quantization_report

    layers = [layer_config(graph, quantized, i, cores) for i in range(len(graph.layers))]
    exits = graph.exit_layers
    config: dict[str, Any] = {
        "format": FORMAT,
        "version": VERSION,
        "device": DEVICE,
        "input": {
            "source": "host",
            "event": "one Spike event per counted event: layer = entry core, "
            "feature = polarity (0 ON, 1 OFF), x, y",
            "shape": list(graph.input_shape),
            "cores": [cores[i] for i in graph.entry_layers],
            "host_map": None if model is None else _host_map(model),
        },
        "dvs_layer": {"pass_sensor_events": False},
        "cnn_layers": layers,
        "clock": {
            "bias_ticks_per_frame": quantized.bias_ticks,
            "leak_clock_period_s": FRAME_PERIOD_S / quantized.bias_ticks,
            "slow_clk_frequency_hz": round(quantized.bias_ticks / FRAME_PERIOD_S),
            "note": "biases are added once per slow (leak) clock tick: set the slow clock to "
            "slow_clk_frequency_hz (sinabs DynapcnnNetwork.to(..., slow_clk_frequency=...))",
        },
        "readout": {
            "cores": [cores[i] for i in exits],
            "neurons": [int(math.prod(graph.layers[i].out_shape)) for i in exits],
            "host_decoder": None if model is None else _host_decoder(model),
        },
        "memory_report": [usage.as_dict() for usage in memory_report(graph, cores)],
        "quantization": quantization_report(quantized),
    }
    if extra:
        config.update(extra)
    return config


def samna_configuration(
    model: nn.Module, cores: list[int], device: str = "speck2fdevkit", bias_ticks: int | str = 1
):
    """samna's configuration object for ``model`` with our core assignment (real samna only).

    Raises ``ImportError`` (from :func:`deployment.speck.samna_support.import_dynapcnn`) when the real
    samna is not installed, and sinabs' ``ValueError`` when samna rejects the configuration.
    """
    from deployment.speck.samna_support import import_dynapcnn
    from deployment.speck.sinabs_bridge import to_sinabs

    dynapcnn = import_dynapcnn()
    network, input_shape = to_sinabs(model, quantized=True, bias_ticks=bias_ticks)
    chip = dynapcnn.DynapcnnNetwork(network, input_shape=input_shape, discretize=True)
    return chip.make_config(layer2core_map=dict(enumerate(cores)), device=device)
