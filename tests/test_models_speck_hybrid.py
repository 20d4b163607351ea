"""``speck_hybrid``: chip encoder (checker, sinabs' mapper), host part (ONNX), warm start, interface."""

from __future__ import annotations

import pytest
import torch

from deployment.speck import check_model
from spiking_attitude import models
from spiking_attitude.errors import InputError
from spiking_attitude.models.speck_hybrid import HostState, SpeckHybridState

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _frames(steps: int, shape, rate: float = 0.5, seed: int = 0) -> torch.Tensor:
    return torch.poisson(torch.full((steps, 1, *shape), rate), generator=torch.Generator().manual_seed(seed))


def test_registered_with_its_options_and_parameter_count():
    assert "speck_hybrid" in models.available()
    model = models.build("speck_hybrid")
    assert model.spec.options["resolution"] == "quarter" and model.spec.options["min_v"] == -1.0
    # chip: 2*16*25 + 16*32*25 + 32*64*9 weights, 3 thresholds (no biases)
    chip = 800 + 12800 + 18432 + 3
    # host: memory ff + rec 2*64*64*9, leak 64, threshold 64; decoder 64*32*9+32, 32*2*9+2;
    # predictor 2*8*8=128 -> 48 -> 4
    host = 73728 + 128 + (18432 + 32) + (576 + 2) + (128 * 48 + 48) + (48 * 4 + 4)
    assert models.count_parameters(model) == chip + host == 131321
    assert models.build_from_spec(model.spec.to_dict()).spec == model.spec


def test_sequence_equals_steps_and_the_host_part_reads_the_chip_spikes():
    torch.manual_seed(0)
    model = models.build("speck_hybrid").eval()
    frames = _frames(6, model.input_shape, 0.5)
    state = model.initial_state(1)
    assert isinstance(state, SpeckHybridState)
    assert [tuple(t.shape[1:]) for t in state] == [
        (16, 64, 64), (32, 32, 32), (64, 16, 16), (64, 16, 16), (64, 16, 16)
    ]  # fmt: skip
    host = model.host_part()
    chip_membranes, host_state = list(state[:3]), host.initial_state(1)
    assert isinstance(host_state, HostState)
    with torch.no_grad():
        sequence, final = model(frames, state)
        split = []
        for frame in frames:
            spikes, chip_membranes = model.chip_step(model.input_map(frame), chip_membranes)
            estimate, host_state = host.step(spikes, host_state)
            split.append(estimate)
    assert torch.equal(sequence, torch.stack(split))
    assert torch.equal(final.membrane, host_state.membrane) and float(final.v0.abs().sum()) > 0


def test_chip_part_passes_our_checker_and_the_host_part_is_skipped():
    from deployment.speck.extract import extract

    model = models.build("speck_hybrid")
    assert check_model(model) == []
    graph = extract(model)
    assert [layer.name for layer in graph.layers] == ["chip.e0", "chip.e1", "chip.e2"]
    assert graph.input_shape == (2, 128, 128)
    # vision_snn's own encoder does not fit (the reason for this variant's geometry)
    assert {v.limit for v in check_model(models.build("vision_snn"))} >= {"kernel_memory", "no_recurrence"}


def test_wider_first_layer_breaks_the_neuron_memory():
    violations = check_model(models.build("speck_hybrid", channels=(32, 32, 64)))
    assert any(v.layer == "chip.e0" and v.limit in ("neuron_memory", "core_assignment") for v in violations)


def test_chip_part_is_mapped_by_sinabs_and_spikes_agree():
    pytest.importorskip("sinabs")
    from fake_samna import fake_samna

    from deployment.speck.sinabs_bridge import to_sinabs

    torch.manual_seed(3)
    model = models.build("speck_hybrid")
    frames = _frames(8, model.input_shape, 1.0, seed=4)
    network, input_shape = to_sinabs(model)
    with fake_samna():
        from sinabs.backend.dynapcnn import DynapcnnNetwork
        from sinabs.backend.dynapcnn.chips.speck2f import Speck2FConfigBuilder

        chip = DynapcnnNetwork(network, input_shape=input_shape, discretize=False)
        cores = Speck2FConfigBuilder.map_layers_to_cores(chip.dynapcnn_layers)
    assert len(chip.dynapcnn_layers) == 3 and len(set(cores.values())) == 3
    membranes, ours = list(model.initial_state(1)[:3]), []
    with torch.no_grad():
        theirs = chip(torch.cat([model.input_map(f) for f in frames]))
        for frame in frames:
            out, membranes = model.chip_step(model.input_map(frame), membranes)
            ours.append(out)
    ours = torch.cat(ours)
    assert ours.sum() > 0 and torch.equal(ours, theirs)


def test_host_part_exports_to_onnx_and_streams_like_torch(tmp_path):
    pytest.importorskip("onnxruntime")
    from deployment.onnx.export import export_onnx, io_names
    from deployment.onnx.runtime import OnnxStreamingRunner

    torch.manual_seed(5)
    model = models.build("speck_hybrid").eval()
    host = model.host_part()
    assert io_names(host) == (["frame", "membrane", "spikes"], ["estimate", "next_membrane", "next_spikes"])
    runner = OnnxStreamingRunner(export_onnx(host, tmp_path / "host.onnx"))
    generator = torch.Generator().manual_seed(6)
    state, onnx_state, worst, outputs = host.initial_state(1), runner.initial_state(1), 0.0, []
    with torch.no_grad():
        for _ in range(20):
            spikes = torch.poisson(torch.full((1, *host.input_shape), 0.5), generator=generator)
            estimate, state = host.step(spikes, state)
            onnx_estimate, onnx_state = runner.step(spikes, onnx_state)
            worst = max(worst, float((estimate - torch.from_numpy(onnx_estimate)).abs().max()))
            outputs.append(estimate)
    assert worst <= 1e-4 and float(torch.stack(outputs).std()) > 0


def test_gradients_reach_every_chip_layer_and_the_host():
    torch.manual_seed(2)
    model = models.build("speck_hybrid")
    estimates, _ = model(_frames(6, model.input_shape, 2.0), model.initial_state(2))
    estimates.pow(2).sum().backward()
    for name, layer in model.chip.named_children():
        assert float(layer.conv.weight.grad.abs().sum()) > 0, name
    assert float(model.memory.block.ff.weight.grad.abs().sum()) > 0


def test_warm_start_copies_vision_snn_where_it_fits(tmp_path):
    from experiments.speck_hybrid_init import main
    from spiking_attitude.train.checkpoint import build_model, read_checkpoint

    out = tmp_path / "init.pt"
    assert main(["--out", str(out)]) == 0
    record = read_checkpoint(out)
    hybrid, source = build_model(record), read_checkpoint("vision_snn")["state_dict"]
    assert record["model"]["name"] == "speck_hybrid"
    assert record["provenance"]["init"]["checkpoint"] == "vision_snn"
    assert torch.equal(hybrid.memory.block.ff.weight, source["memory.block.ff.weight"])
    assert torch.equal(hybrid.decoder.d1.conv.weight, source["decoder.d1.conv.weight"])
    hidden = source["predictor.hidden.weight"].reshape(48, 2, 8, 10)
    assert torch.equal(hybrid.predictor.hidden.weight.reshape(48, 2, 8, 8), hidden[..., 1:9])
    # e0: the 16 first-layer filters with the largest weights into vision_snn's e2, x log(2)/threshold
    keep = source["encoder.e2.conv.weight"].abs().sum(dim=(0, 2, 3)).topk(16).indices.sort().values
    scale = torch.log(torch.tensor(2.0)) / source["encoder.e1.spike.threshold"][keep]
    expected = source["encoder.e1.conv.weight"][keep] * scale[:, None, None, None]
    torch.testing.assert_close(hybrid.chip.e0.conv.weight, expected)
    assert not torch.equal(hybrid.chip.e0.conv.weight, models.build("speck_hybrid").chip.e0.conv.weight)


def test_bad_options_name_the_field():
    with pytest.raises(InputError, match="channels"):
        models.build("speck_hybrid", channels=(16, 32))
    with pytest.raises(InputError, match="surrogate"):
        models.build("speck_hybrid", surrogate="arctan")
    with pytest.raises(InputError, match="memory_readout"):
        models.build("speck_hybrid", memory_readout="both")
    model = models.build("speck_hybrid")
    with pytest.raises(InputError, match="frame"):
        model.step(torch.zeros(1, 2, 240, 320), model.initial_state(1))


def test_analysis_splits_the_energy_into_chip_and_host():
    from spiking_attitude.analysis.energy import FIGURES
    from spiking_attitude.analysis.report import analyze

    torch.manual_seed(7)
    model = models.build("speck_hybrid").eval()
    frames = _frames(5, model.input_shape, 0.5, seed=8)
    report = analyze(model, frames, chip_mappable=True, with_architecture_rows=False).report
    split = report["energy_split"]
    assert split["chip"]["layers"] == ["chip.e0.conv", "chip.e1.conv", "chip.e2.conv"]
    assert split["host"]["layers"][0] == "memory.block.ff" and "predictor.output" in split["host"]["layers"]
    per_layer = {layer["layer"]: layer for layer in report["synops"]["per_layer"]}
    chip_synops = sum(per_layer[name]["synops_per_step"] for name in split["chip"]["layers"])
    assert chip_synops > 0 and split["chip"]["synops_per_estimate"] == pytest.approx(chip_synops)
    resting_uj = FIGURES["speck_resting_power"].value * 1e-3 * 0.005 * 1e6
    low = resting_uj + chip_synops * FIGURES["speck_synop_low"].value * 1e-6
    assert split["chip"]["speck_low_uJ"] == pytest.approx(low)
    host_dense = sum(per_layer[name]["dense_macs_per_step"] for name in split["host"]["layers"])
    assert split["host"]["dense_45nm_uJ"] == pytest.approx(host_dense * 4.6e-6)
    vision = analyze(models.build("vision", resolution="quarter"), frames, with_architecture_rows=False)
    assert vision.report["energy_split"] is None
