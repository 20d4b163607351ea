"""experiments/speck_quantization.py: float vs chip integers on a dataset folder, per split and layer."""

from __future__ import annotations

import json

import pytest
import torch
import yaml

from spiking_attitude import models
from spiking_attitude.train.checkpoint import save_checkpoint

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_float_and_integer_figures_and_the_largest_firing_difference(tmp_path, capsys):
    from conftest import write_synthetic_recording

    from experiments.speck_quantization import main

    data = tmp_path / "heldout"
    (data / "test_arena").mkdir(parents=True)
    write_synthetic_recording(
        data / "test_arena" / "a.h5", duration_s=0.5, width=160, height=120, event_rate=2e5
    )
    (data / "splits.yaml").write_text(yaml.safe_dump({"test_arena": ["test_arena/a.h5"]}))
    torch.manual_seed(0)
    checkpoint = tmp_path / "hybrid.pt"
    save_checkpoint(
        checkpoint,
        models.build("speck_hybrid"),
        config={"data": {"resolution": "quarter"}},
        data={"label_mean": [0.0, 0.0, 0.0, 0.0]},
    )
    out = tmp_path / "out"
    assert main([str(checkpoint), "--data", str(data), "--out", str(out)]) == 0
    result = json.loads((out / "quantization.json").read_text())
    block = result["splits"]["test_arena"]
    assert block["float"]["n_frames"] == block["quantized"]["n_frames"] == 100
    assert set(block["layers"]) == {"chip.e0.neuron", "chip.e1.neuron", "chip.e2.neuron"}
    differences = {name: abs(entry["difference"]) for name, entry in block["layers"].items()}
    assert block["largest_firing_difference"]["layer"] == max(differences, key=differences.get)
    assert block["layers"]["chip.e0.neuron"]["float_spikes_per_neuron_step"] > 0
    assert "| test_arena | 100 |" in (out / "quantization.md").read_text()
    assert result["bias_ticks"] == 1  # nothing recorded in the checkpoint: sinabs' one tick a frame
    ticked = tmp_path / "ticked"
    assert main([str(checkpoint), "--data", str(data), "--out", str(ticked), "--bias-ticks", "4"]) == 0
    assert json.loads((ticked / "quantization.json").read_text())["bias_ticks"] == 4
    assert "leak clock at 800 Hz" in (ticked / "quantization.md").read_text()
    assert main([str(checkpoint), "--data", str(data), "--out", str(ticked), "--bias-ticks", "x"]) == 2
    assert "--bias-ticks" in capsys.readouterr().err


def test_missing_splits_file_is_one_clear_error(tmp_path, capsys):
    from experiments.speck_quantization import main

    assert main(["speck", "--data", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "splits.yaml" in capsys.readouterr().err
