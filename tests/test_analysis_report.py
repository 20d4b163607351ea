"""The analysis of real model runs, and ``spiking-attitude analyze`` on a recording written to disk."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

import neuron_models as nm
from spiking_attitude import models
from spiking_attitude.analysis import analyze
from spiking_attitude.analysis.energy import FIGURES
from spiking_attitude.cli.main import main
from spiking_attitude.train.checkpoint import save_checkpoint

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _frames(steps: int, rate: float, seed: int = 0) -> torch.Tensor:
    generator = torch.Generator().manual_seed(seed)
    return torch.poisson(torch.full((steps, 1, 2, 240, 320), rate), generator=generator)


def _speck_spikes_by_hand(model, frames):
    """Run the chip layers by hand: spikes of every IF layer (before pooling) and synops of every conv
    (events in each output's window, summed over outputs, times the output channels)."""
    state = model.initial_state(1)
    membranes = list(state[:6])
    spikes = [0.0] * 6
    synops = [0.0] * 6
    at_min_v = [0.0] * 6  # share of membranes at the lower bound, summed over steps
    with torch.no_grad():
        for frame in frames:
            x = model.input_map(frame)
            for i, layer in enumerate(model.chip):
                synops[i] += (
                    float(
                        torch.nn.functional.conv2d(
                            x.sum(1, keepdim=True),
                            torch.ones(1, 1, *layer.conv.kernel_size),
                            stride=layer.conv.stride,
                            padding=layer.conv.padding,
                        ).sum()
                    )
                    * layer.conv.out_channels
                )
                s, st = layer.neuron(layer.conv(x), nm.IFState(membranes[i]))
                membranes[i] = st.v
                spikes[i] += float(s.sum())
                at_min_v[i] += float((st.v <= layer.neuron.config.min_v).double().mean())
                x = nm.sum_pool2d(s, layer.pool)
    return spikes, synops, at_min_v


def test_speck_firing_and_synops_equal_a_run_by_hand():
    torch.manual_seed(0)
    model = models.build("speck")
    frames = _frames(6, 0.5)
    report = analyze(model, frames, chip_mappable=True, with_architecture_rows=False).report
    spikes, synops, _ = _speck_spikes_by_hand(model, frames)
    for i, layer in enumerate(report["firing"]["per_layer"]):
        neurons = layer["neurons"]
        assert layer["spikes_per_neuron_per_step"] == pytest.approx(spikes[i] / (neurons * len(frames)))
        assert layer["firing_rate_hz"] == pytest.approx(layer["spikes_per_neuron_per_step"] * 200)
    chip_layers = [row for row in report["synops"]["per_layer"] if row["layer"].startswith("chip.")]
    assert [row["input"] for row in chip_layers] == ["counts"] * 6
    for i, row in enumerate(chip_layers):
        assert row["synops_per_step"] == pytest.approx(synops[i] / len(frames))
    assert report["synops"]["per_estimate"] == pytest.approx(sum(synops) / len(frames))
    row = report["energy"]["rows"][0]
    assert row["speck_low_uJ"] == pytest.approx(0.42e-3 * 0.005 * 1e6 + sum(synops) / len(frames) * 2.5e-6)
    # More input events, more synaptic operations (the count follows the data).
    busier = analyze(model, _frames(6, 1.0), chip_mappable=True, with_architecture_rows=False).report
    assert busier["synops"]["per_estimate"] > report["synops"]["per_estimate"]


def test_share_of_speck_membranes_held_at_the_lower_bound():
    """``at_min_v_share``: the "dead" membranes of a Speck network (a negative drift pins them at
    ``min_v``), equal to a count by hand, and absent for LIF neurons, which have no lower bound."""
    torch.manual_seed(0)
    model = models.build("speck")
    frames = _frames(12, 0.5)
    before = analyze(model, frames, chip_mappable=True, with_architecture_rows=False).report
    with torch.no_grad():
        for layer in list(model.chip)[2:]:
            layer.conv.bias.fill_(-0.5)  # a drift of -0.5 per step: at min_v (-4) after a few steps
    report = analyze(model, frames, chip_mappable=True, with_architecture_rows=False).report
    _, _, at_min_v = _speck_spikes_by_hand(model, frames)
    shares = [layer["at_min_v_share"] for layer in report["firing"]["per_layer"]]
    assert shares == pytest.approx([a / len(frames) for a in at_min_v])
    unpinned = [layer["at_min_v_share"] for layer in before["firing"]["per_layer"]]
    assert shares[:2] == pytest.approx(unpinned[:2])  # the layers before the drift are unchanged
    assert all(s > u + 0.1 for s, u in zip(shares[2:], unpinned[2:])), (shares, unpinned)
    snn = analyze(models.build("vision_snn"), _frames(2, 0.5), with_architecture_rows=False).report
    lif = [layer for layer in snn["firing"]["per_layer"] if layer["kind"] == "lif"]
    assert lif and all(layer["at_min_v_share"] is None for layer in lif)


def test_vision_snn_layers_fed_by_spikes_are_counted_as_synops_and_elu_layers_as_macs():
    torch.manual_seed(0)
    report = analyze(models.build("vision_snn"), _frames(3, 0.2), with_architecture_rows=False).report
    inputs = {row["layer"]: row["input"] for row in report["synops"]["per_layer"]}
    assert inputs["encoder.e1.conv"] == "graded"  # log1p-normalised counts
    assert inputs["encoder.e2.conv"] == inputs["encoder.e3.conv"] == "counts"  # binary spikes
    assert inputs["memory.block.ff"] == inputs["memory.block.rec"] == "counts"
    assert inputs["decoder.d2.conv"] == inputs["predictor.hidden"] == "graded"  # ELU outputs
    kinds = {layer["layer"]: layer["kind"] for layer in report["firing"]["per_layer"]}
    assert kinds == {
        "encoder.e1.spike": "binary",
        "encoder.e2.spike": "binary",
        "encoder.e3.spike": "binary",
        "memory.block.neuron": "lif",
    }
    sparsity = {row["layer"]: row for row in report["activation_sparsity"]}
    assert set(sparsity) == {k for k, v in inputs.items() if v == "graded"}
    for row in sparsity.values():
        assert 0.0 <= row["input_near_zero_share"] <= 1.0 and 0.0 <= row["input_nonzero_share"] <= 1.0
    counts = report["synops"]
    assert counts["per_estimate"] < counts["dense_macs_per_estimate"]
    assert counts["baseline"]["variant"] == "vision"


def test_vision_has_no_synops_and_carries_the_papers_measured_figure():
    torch.manual_seed(0)
    report = analyze(models.build("vision"), _frames(2, 0.2)).report
    assert report["synops"]["per_estimate"] == 0.0
    assert report["firing"]["per_layer"] == []
    rows = {row["variant"]: row for row in report["energy"]["rows"]}
    assert rows["vision"]["measured_system_uJ"] == pytest.approx(
        FIGURES["jetson_orin_nx_per_estimate"].value * 1e3
    )
    assert rows["vision"]["dense_45nm_uJ"] == rows["vision"]["event_45nm_uJ"]
    assert set(rows) == {"vision", "vision_motor", "vision_gyro", "vision_ff"}
    assert rows["vision_ff"]["dense_45nm_uJ"] < rows["vision"]["dense_45nm_uJ"]


def test_analyze_command_writes_json_and_figures(tmp_path, synthetic_recording):
    torch.manual_seed(0)
    speck, snn = tmp_path / "speck.pt", tmp_path / "vision_snn.pt"
    save_checkpoint(speck, models.build("speck"))
    save_checkpoint(snn, models.build("vision_snn"))
    out = tmp_path / "analysis"
    args = ["--data", str(synthetic_recording), "--out", str(out), "--max-frames", "12", "--no-progress"]
    code = main(["analyze", "--checkpoint", str(speck), str(snn), *args])
    assert code == 0
    document = json.loads((out / "analysis.json").read_text())
    assert {"firing", "synops", "energy", "source", "runs"} <= set(document)
    assert [run["label"] for run in document["runs"]] == ["speck", "vision_snn"]
    assert [run["chip_mappable"] for run in document["runs"]] == [True, False]
    rows = {row["variant"]: row for row in document["energy"]["rows"]}
    assert rows["speck"]["speck_low_uJ"] is not None and rows["vision_snn"]["speck_low_uJ"] is None
    assert document["runs"][0]["input"]["n_frames"] == 12
    for name in (
        "firing_rates.png",
        "neuron_rates_speck.png",
        "neuron_rates_vision_snn.png",
        "energy_per_estimate.png",
    ):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert np.isfinite([row["dense_45nm_uJ"] for row in document["energy"]["rows"]]).all()


def test_analyze_command_bad_input_is_one_line(tmp_path, capsys, synthetic_recording):
    missing = tmp_path / "missing.pt"
    code = main(
        ["analyze", "--checkpoint", str(missing), "--data", str(synthetic_recording), "--out", str(tmp_path)]
    )
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "missing.pt" in err[0]


def test_analyze_a_real_recording_without_labels(tmp_path, real_data):
    """The DVXplorer Lite sample (320x240, no labels): binned straight to the model's input."""
    pytest.importorskip("dv_processing")
    converted = tmp_path / "dvx.h5"
    assert (
        main(["convert", str(real_data / "dvxplorer_lite" / "static_imu.aedat4"), "--out", str(converted)])
        == 0
    )
    torch.manual_seed(0)
    checkpoint = tmp_path / "speck.pt"
    save_checkpoint(checkpoint, models.build("speck"))
    out = tmp_path / "analysis"
    assert (
        main(
            [
                "analyze",
                "--checkpoint",
                str(checkpoint),
                "--data",
                str(converted),
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    run = json.loads((out / "analysis.json").read_text())["runs"][0]
    assert run["input"]["n_frames"] == 118  # 0.59 s of events in 5 ms windows
    assert 900 < run["input"]["events_per_frame_mean"] < 1000  # 111,954 events / 118 frames
    assert run["synops"]["per_estimate"] > 0
