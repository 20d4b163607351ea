"""``spiking-attitude export {onnx,nir,speck}`` end to end on checkpoints and a recording on disk."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
import yaml

from deployment.speck.quantize import quantize_layer
from spiking_attitude import models
from spiking_attitude.cli.main import main
from spiking_attitude.train.checkpoint import read_checkpoint, save_checkpoint

pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def quarter_recording(tmp_path_factory):
    from conftest import write_synthetic_recording

    folder = tmp_path_factory.mktemp("export_data")
    return write_synthetic_recording(
        folder / "quarter.h5", duration_s=1.5, width=160, height=120, event_rate=2e5
    )


def _checkpoint(tmp_path: Path, name: str, **options) -> Path:
    torch.manual_seed(0)
    path = tmp_path / f"{name}.pt"
    data = {"resolution": "quarter"}  # how the frames were made (the evaluation reads it)
    save_checkpoint(path, models.build(name, resolution="quarter", **options), config={"data": data})
    return path


def test_export_onnx(tmp_path, capsys):
    checkpoint = _checkpoint(tmp_path, "vision_gyro")
    out = tmp_path / "model.onnx"
    assert (
        main(["export", "onnx", "--checkpoint", str(checkpoint), "--out", str(out), "--verify-steps", "5"])
        == 0
    )
    printed = capsys.readouterr().out
    assert out.is_file() and "inputs frame, aux, memory, aux_memory" in printed
    assert "over 5 streamed steps" in printed


def test_export_onnx_of_the_host_part_of_speck_hybrid(tmp_path, capsys):
    checkpoint = _checkpoint(tmp_path, "speck_hybrid")
    out = tmp_path / "host.onnx"
    args = ["export", "onnx", "--checkpoint", str(checkpoint), "--out", str(out), "--verify-steps", "5"]
    assert main([*args, "--host-part"]) == 0
    printed = capsys.readouterr().out
    assert (
        out.is_file() and "inputs frame, membrane, spikes" in printed and "over 5 streamed steps" in printed
    )
    refused = tmp_path / "vision.onnx"
    vision = ["export", "onnx", "--checkpoint", str(_checkpoint(tmp_path, "vision")), "--out", str(refused)]
    assert main([*vision, "--host-part"]) == 2
    assert "host part" in capsys.readouterr().err and not refused.exists()


def test_export_nir_of_speck_and_refusal_of_vision(tmp_path, capsys):
    nir = pytest.importorskip("nir")
    out = tmp_path / "speck.nir"
    assert (
        main(["export", "nir", "--checkpoint", str(_checkpoint(tmp_path, "speck")), "--out", str(out)]) == 0
    )
    assert "not in the graph" in capsys.readouterr().out
    assert "chip" in nir.read(str(out)).nodes
    refused = tmp_path / "vision.nir"
    assert (
        main(["export", "nir", "--checkpoint", str(_checkpoint(tmp_path, "vision")), "--out", str(refused)])
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "ConvGRU" in err[0] and not refused.exists()


def test_export_speck_writes_the_documented_configuration(tmp_path, capsys, quarter_recording):
    out = tmp_path / "speck"
    checkpoint = _checkpoint(tmp_path, "speck")
    args = ["export", "speck", "--checkpoint", str(checkpoint), "--out", str(out)]
    assert main([*args, "--data", str(quarter_recording), "--max-frames", "50"]) == 0
    printed = capsys.readouterr().out
    assert "core  layer" in printed and "quantized:" in printed
    config = json.loads((out / "speck_config.json").read_text())
    assert config["format"] == "spiking-attitude/speck-config" and config["device"] == "speck2f"
    assert {"input", "dvs_layer", "cnn_layers", "clock", "readout", "memory_report", "quantization"} <= set(
        config
    )
    assert [layer["name"] for layer in config["cnn_layers"]] == [f"chip.c{i}" for i in range(6)]
    assert len({layer["core"] for layer in config["cnn_layers"]}) == 6
    model = models.build("speck", resolution="quarter")
    model.load_state_dict(read_checkpoint(checkpoint)["state_dict"])
    first = config["cnn_layers"][0]
    q = quantize_layer("c0", model.chip[0].conv.weight, model.chip[0].conv.bias, 1.0, -4.0)
    assert first["weights"] == q.weight.transpose(2, 3).tolist() and first["threshold_high"] == q.threshold
    assert config["cnn_layers"][-1]["monitor_enable"] and config["cnn_layers"][-1]["destinations"] == []
    metrics = json.loads((out / "quantization_metrics.json").read_text())
    assert metrics["n_frames"] == 50
    for name in ("float", "quantized"):
        assert {"attitude_rmse_deg", "attitude_masd_deg", "rate_rmse_dps", "rate_masd_dps"} <= set(
            metrics[name]
        )
    assert (out / "memory_report.txt").read_text().startswith("core")


def test_export_speck_of_vision_snn_lists_violations_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "snn"
    code = main(
        ["export", "speck", "--checkpoint", str(_checkpoint(tmp_path, "vision_snn")), "--out", str(out)]
    )
    assert code == 1
    lines = capsys.readouterr().err.strip().splitlines()
    assert "Speck cannot run this network" in lines[0]
    violations = lines[1:]
    text = "\n".join(violations)
    for limit in ("no_leak", "no_recurrence", "square_kernel", "neuron_model", "input_size", "output_size"):
        assert f": {limit}: " in text, limit
    assert all(line.startswith("  ") and line.count(":") >= 2 for line in violations)
    assert not out.exists()


def test_quantization_aware_finetuning_from_the_command_line(tmp_path, capsys, quarter_recording):
    checkpoint = _checkpoint(tmp_path, "speck")
    config = tmp_path / "qat.yaml"
    config.write_text(
        yaml.safe_dump(
            {
                "model": {"name": "speck", "options": {"resolution": "quarter"}},
                "data": {"train": [str(quarter_recording)], "slice_frames": 20, "window_frames": 10},
                "optim": {"batch_size": 2, "lr": 1e-3, "max_steps": 100},  # --qat-steps overrides
                "validation": {"enabled": False},
                "run": {"threads": 1, "progress": False, "log_every": 1},
            }
        )
    )
    out = tmp_path / "qat"
    args = [
        "export",
        "speck",
        "--checkpoint",
        str(checkpoint),
        "--out",
        str(out),
        "--qat-config",
        str(config),
    ]
    assert main([*args, "--qat-steps", "3", "--data", str(quarter_recording), "--max-frames", "40"]) == 0
    assert "fine-tuned with fake quantization for 3 steps" in capsys.readouterr().out
    tuned = read_checkpoint(out / "speck_qat.pt")
    original = read_checkpoint(checkpoint)
    assert tuned["metrics"]["qat"]["steps"] == 3
    key = "chip.c0.conv.weight"
    assert not torch.equal(tuned["state_dict"][key], original["state_dict"][key])  # it trained
    weights = tuned["state_dict"]
    threshold = float(weights["chip.c0.neuron.threshold"])
    q = quantize_layer("c0", weights[key], weights["chip.c0.conv.bias"], threshold, -4.0)
    weight = weights[key]
    assert torch.allclose(weight * q.scale, q.weight.float(), atol=1e-3)  # on the chip's grid
    metrics = json.loads((out / "quantization_metrics.json").read_text())
    assert {"float", "quantized", "qat_float", "qat_quantized"} <= set(metrics)
    exported = json.loads((out / "speck_config.json").read_text())
    assert exported["cnn_layers"][0]["weights"] == q.weight.transpose(2, 3).tolist()


def test_export_speck_of_speck_hybrid_writes_the_chip_part_only(tmp_path, capsys, quarter_recording):
    out = tmp_path / "hybrid"
    checkpoint = _checkpoint(tmp_path, "speck_hybrid")
    args = ["export", "speck", "--checkpoint", str(checkpoint), "--out", str(out)]
    assert main([*args, "--data", str(quarter_recording), "--max-frames", "30"]) == 0
    config = json.loads((out / "speck_config.json").read_text())
    assert [layer["name"] for layer in config["cnn_layers"]] == ["chip.e0", "chip.e1", "chip.e2"]
    assert config["cnn_layers"][-1]["monitor_enable"] and config["readout"]["neurons"] == [64 * 16 * 16]
    metrics = json.loads((out / "quantization_metrics.json").read_text())
    assert metrics["n_frames"] == 30 and {"float", "quantized"} <= set(metrics)


def test_export_speck_takes_the_bias_ticks_from_the_option_or_else_the_checkpoint(tmp_path, capsys):
    """``--bias-ticks N`` sets the chip's leak clock to N ticks a frame and stores per-tick biases;
    without it the checkpoint's recorded choice (``deployment.speck.bias_ticks``) is used; a bad
    value is one line naming the option, before anything is written."""
    from spiking_attitude.train.checkpoint import atomic_torch_save

    torch.manual_seed(0)
    model = models.build("speck", resolution="quarter", min_v=0.0)
    with torch.no_grad():
        for layer in model.chip:
            layer.conv.bias.uniform_(-0.5, 0.5)
    checkpoint = tmp_path / "speck.pt"
    save_checkpoint(checkpoint, model, config={"data": {"resolution": "quarter"}})
    out = tmp_path / "four"
    assert (
        main(["export", "speck", "--checkpoint", str(checkpoint), "--out", str(out), "--bias-ticks", "4"])
        == 0
    )
    assert "bias ticks per frame 4" in capsys.readouterr().out
    config = json.loads((out / "speck_config.json").read_text())
    assert config["clock"]["bias_ticks_per_frame"] == 4
    assert config["clock"]["slow_clk_frequency_hz"] == 800
    assert config["clock"]["leak_clock_period_s"] == pytest.approx(0.00125)
    layer = model.chip[1]
    q = quantize_layer("c1", layer.conv.weight, layer.conv.bias, 1.0, 0.0, bias_ticks=4)
    assert config["cnn_layers"][1]["biases"] == q.bias.tolist()
    assert {row["bias_ticks"] for row in config["quantization"]} == {4}

    record = read_checkpoint(checkpoint)
    record.pop("_path")
    record["deployment"] = {"speck": {"bias_ticks": 8}}
    atomic_torch_save(record, checkpoint)
    assert main(["export", "speck", "--checkpoint", str(checkpoint), "--out", str(tmp_path / "rec")]) == 0
    assert (
        json.loads((tmp_path / "rec" / "speck_config.json").read_text())["clock"]["bias_ticks_per_frame"] == 8
    )

    args = ["export", "speck", "--checkpoint", str(checkpoint), "--out", str(tmp_path / "bad")]
    assert main([*args, "--bias-ticks", "0"]) == 2
    assert "--bias-ticks" in capsys.readouterr().err
    assert not (tmp_path / "bad" / "speck_config.json").exists()
