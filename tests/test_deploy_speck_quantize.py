"""Speck quantization: 8-bit weights and biases, 16-bit thresholds, one scale, all-zero check, QAT."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from deployment.speck.extract import extract
from deployment.speck.graph import ChipGraph, ChipLayer, NeuronInfo
from deployment.speck.quantize import (
    QuantizationError,
    bias_ticks_for,
    check_not_all_zero,
    disable_fake_quantization,
    discretization_scale,
    enable_fake_quantization,
    integer_model,
    layer_scale,
    quantization_report,
    quantize_graph,
    quantize_layer,
)
from spiking_attitude import models

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_ranges_and_one_scale_per_layer():
    torch.manual_seed(0)
    model = models.build("speck")
    with torch.no_grad():
        for layer in model.chip:
            layer.conv.bias.uniform_(-0.2, 0.2)
    quantized = quantize_graph(extract(model))
    for q, layer in zip(quantized.layers, model.chip):
        assert -128 <= int(q.weight.min()) and int(q.weight.max()) <= 127
        assert -128 <= int(q.bias.min()) and int(q.bias.max()) <= 127
        assert -(2**15) <= q.min_v_mem < 0 < q.threshold <= 2**15 - 1
        # One factor for everything: the integers are the float values times the same scale.
        assert q.threshold == round(float(layer.neuron.threshold.detach()) * q.scale)
        assert torch.equal(q.weight, torch.round(layer.conv.weight.detach() * q.scale).int())
        # The scale is the largest that fits: one of the four reaches its limit.
        limits = [q.weight.abs().max() >= 127, q.bias.abs().max() >= 127, abs(q.min_v_mem) >= 2**15 - 1]
        assert any(bool(x) for x in limits) or q.threshold >= 2**15 - 1
    report = quantization_report(quantized)
    assert [row["layer"] for row in report] == [f"chip.c{i}" for i in range(6)]
    check_not_all_zero(quantized)


def test_a_layer_whose_weights_all_round_to_zero_is_named():
    # Weights of 1e-5 next to a threshold of 1 and a lower bound of -100: the 16-bit threshold
    # range sets the scale (327.67) and every weight rounds to zero.
    layer = ChipLayer(
        name="net.tiny",
        in_shape=(2, 8, 8),
        out_channels=4,
        kernel=(3, 3),
        weight=torch.full((4, 2, 3, 3), 1e-5),
        bias=None,
        neuron=NeuronInfo(kind="if", threshold=1.0, min_v_mem=-100.0),
    )
    good = dataclasses.replace(layer, name="net.fine", weight=torch.full((4, 2, 3, 3), 0.5))
    quantized = quantize_graph(ChipGraph((2, 8, 8), [good, layer]))
    with pytest.raises(QuantizationError, match=r"net\.tiny") as error:
        check_not_all_zero(quantized)
    assert "net.fine" not in str(error.value)


def test_layer_without_lower_bound_uses_the_chips_floor_not_sinabs_pitfall():
    weight = torch.linspace(-0.05, 0.05, 18).reshape(2, 1, 3, 3)
    q = quantize_layer("l", weight, None, threshold=1.0, min_v=None)
    assert q.min_v_from_floor and q.min_v_mem == -(2**15)
    assert q.scale == pytest.approx(127 / 0.05, rel=1e-6)
    assert layer_scale(weight, None, 1.0, -(2**15)) <= 1.0  # what sinabs' -2^15 float bound would do


def test_integer_model_computes_in_the_chips_integers():
    torch.manual_seed(1)
    model = models.build("speck", resolution="quarter")
    integer = integer_model(model)
    for layer in integer.chip:
        w = layer.conv.weight.detach()
        assert torch.equal(w, torch.round(w)) and float(w.abs().max()) <= 128
        assert float(layer.neuron.threshold.detach()) == round(float(layer.neuron.threshold.detach()))
        assert layer.neuron.config.min_v == round(layer.neuron.config.min_v)
    # The original is untouched.
    assert float(model.chip[0].conv.weight.detach().abs().max()) < 1.0


def test_fake_quantization_rounds_forward_and_passes_gradients_straight_through():
    torch.manual_seed(2)
    model = models.build("speck", resolution="quarter")
    reference = [layer.conv.weight.detach().clone() for layer in model.chip]
    assert enable_fake_quantization(model) == 6
    for layer, original in zip(model.chip, reference):
        q = quantize_layer(
            "x", original, layer.conv.bias, float(layer.neuron.threshold.detach()), layer.neuron.config.min_v
        )
        assert torch.allclose(layer.conv.weight * q.scale, q.weight.float(), atol=1e-3)
        assert torch.equal(layer.conv.parametrizations.weight.original, original)
    frames = torch.poisson(
        torch.full((6, 1, *model.input_shape), 4.0), generator=torch.Generator().manual_seed(3)
    )
    estimates, _ = model(frames, model.initial_state(1))
    estimates.pow(2).sum().backward()
    for layer in model.chip:
        assert float(layer.conv.parametrizations.weight.original.grad.abs().sum()) > 0
    disable_fake_quantization(model)
    for layer in model.chip:
        assert not hasattr(layer.conv, "parametrizations")
        w = layer.conv.weight.detach()
        q = quantize_layer(
            "x", w, layer.conv.bias, float(layer.neuron.threshold.detach()), layer.neuron.config.min_v
        )
        assert torch.allclose(w * q.scale, q.weight.float(), atol=1e-3)  # baked values sit on the grid
    assert set(model.state_dict()) == set(models.build("speck", resolution="quarter").state_dict())


def _biased_layer(weight_max: float, bias_max: float, name: str = "net.b") -> ChipLayer:
    generator = torch.Generator().manual_seed(3)
    weight = (torch.rand(8, 4, 3, 3, generator=generator) * 2 - 1) * weight_max
    bias = torch.linspace(-bias_max, bias_max, 8)
    return ChipLayer(
        name=name,
        in_shape=(4, 8, 8),
        out_channels=8,
        kernel=(3, 3),
        padding=(1, 1),
        weight=weight,
        bias=bias,
        neuron=NeuronInfo(kind="if", threshold=1.0, min_v_mem=0.0),
    )


def test_bias_ticks_let_the_weights_set_the_scale_when_the_bias_is_large():
    """A folded batch norm's bias 50x the largest weight: with one tick a frame the bias sets the
    scale and the weights keep seven levels; with enough ticks the weights set it again, and the
    per-tick integers added N times give the bias to within N/2 units."""
    layer = _biased_layer(weight_max=0.1, bias_max=5.0)
    one = quantize_layer("b", layer.weight, layer.bias, 1.0, 0.0)
    assert one.scale == pytest.approx(127 / 5.0, rel=1e-6)
    assert int(one.weight.abs().max()) <= 3  # seven weight levels left of 255
    ticks = bias_ticks_for(ChipGraph((4, 8, 8), [layer]))
    assert ticks == 64  # 5 / 32 > 0.1 >= 5 / 64: the first that frees the weights, the bias keeps 100 levels
    many = quantize_layer("b", layer.weight, layer.bias, 1.0, 0.0, bias_ticks=ticks)
    assert many.scale == discretization_scale(layer.weight, 8)  # the weights' own scale
    assert many.zero_share < 0.01 and int(many.bias.abs().max()) <= 127
    error = (many.bias_per_step.float() - layer.bias * many.scale).abs().max()
    assert float(error) <= ticks / 2
    # One clock for the chip: a layer with a small bias loses it to many ticks (25 / N levels), so
    # the choice balances the two layers (2.5 N weight levels in the other) instead of taking 64.
    small = _biased_layer(weight_max=0.5, bias_max=0.1, name="net.small")
    graph = ChipGraph((4, 8, 8), [small, layer])
    assert bias_ticks_for(graph) == 4
    assert int(quantize_layer("s", small.weight, small.bias, 1.0, 0.0, bias_ticks=64).bias.abs().max()) == 0
    quantized = quantize_graph(graph, "auto")
    assert quantized.bias_ticks == 4 and {q.bias_ticks for q in quantized.layers} == {4}
    assert quantization_report(quantized)[1]["bias_ticks"] == 4
    assert bias_ticks_for(ChipGraph((4, 8, 8), [dataclasses.replace(layer, bias=None)])) == 1
    with pytest.raises(ValueError, match="bias_ticks"):
        quantize_graph(graph, 0)


def test_integer_model_adds_the_ticks_of_a_frame_at_each_step():
    """The integer twin's per-step bias is N ticks of the stored per-tick integers, at the scale the
    weights set once the ticks free it; its estimates then differ from the float network's by the
    rounding only."""
    torch.manual_seed(0)
    model = models.build("speck", resolution="quarter", min_v=0.0, readout_layer="c4", bias=True)
    with torch.no_grad():
        for layer in model.chip:
            layer.conv.weight.mul_(0.05)  # small weights, biases near the threshold (a folded norm)
            layer.conv.bias.uniform_(-1.0, 1.0)
    graph = extract(model)
    ticks = bias_ticks_for(graph)
    assert ticks > 1
    quantized = quantize_graph(graph, ticks)
    integer = integer_model(model, ticks)
    for layer, q in zip(integer.chip, quantized.layers):
        assert torch.equal(layer.conv.weight.detach(), q.weight.float())
        assert torch.equal(layer.conv.bias.detach(), (q.bias * ticks).float())
        assert float(layer.neuron.threshold.detach()) == q.threshold
    assert torch.equal(integer_model(model, "auto").chip[2].conv.bias, integer.chip[2].conv.bias)
    one = integer_model(model, 1)
    assert not torch.equal(one.chip[2].conv.weight, integer.chip[2].conv.weight)
    frames = torch.poisson(torch.full((10, 1, *model.input_shape), 0.2))
    with torch.no_grad():
        estimates = integer(frames, integer.initial_state(1))[0]
    assert torch.isfinite(estimates).all()
