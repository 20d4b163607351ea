"""experiments/speck_hybrid_distill.py: the teacher's cells, and a short run that moves only the chip."""

from __future__ import annotations

import pytest
import torch
import yaml

from spiking_attitude.train.checkpoint import read_checkpoint

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_teacher_cells_are_the_central_columns_shifted_by_half_a_row():
    from experiments.speck_hybrid_distill import teacher_target

    spikes = torch.zeros(1, 1, 15, 20)
    spikes[0, 0, 0, 2] = 1.0  # top row, first central column
    spikes[0, 0, 14, 17] = 1.0  # bottom row, last central column
    spikes[0, 0, 7, 1] = 1.0  # outside the central 16 columns
    target = teacher_target(spikes, (16, 16))
    assert target.shape == (1, 1, 16, 16)
    assert target[0, 0, 0, 0] == 0.5 and target[0, 0, 1, 0] == 0.5  # rows 0 and 1 share teacher row 0
    assert target[0, 0, 14, 15] == 0.5 and target[0, 0, 15, 15] == 0.5
    assert float(target.sum()) == 2.0


def test_a_short_distillation_moves_only_the_chip_layers(tmp_path, capsys):
    from conftest import write_synthetic_recording

    from experiments.speck_hybrid_distill import main
    from experiments.speck_hybrid_init import main as make_init

    recording = write_synthetic_recording(
        tmp_path / "a.h5", duration_s=0.6, width=160, height=120, event_rate=2e5
    )
    init = tmp_path / "init.pt"
    assert make_init(["--out", str(init)]) == 0
    config = tmp_path / "distil.yaml"
    config.write_text(
        yaml.safe_dump(
            {
                "model": {"name": "speck_hybrid", "options": {"resolution": "quarter"}, "init": str(init)},
                "data": {"train": [str(recording)], "slice_frames": 20, "window_frames": 10},
                "optim": {"batch_size": 2, "max_steps": 10},
                "validation": {"enabled": False},
                "run": {"threads": 1, "progress": False},
            }
        )
    )
    out = tmp_path / "distilled.pt"
    assert main(["--config", str(config), "--steps", "3", "--out", str(out)]) == 0
    before, after = read_checkpoint(init)["state_dict"], read_checkpoint(out)["state_dict"]
    moved = {key for key in after if not torch.equal(before[key], after[key])}
    assert moved and all(key.startswith("chip.") for key in moved)  # the host part stays vision_snn's
    assert not torch.equal(before["chip.e1.conv.weight"], after["chip.e1.conv.weight"])
    assert read_checkpoint(out)["provenance"]["teacher"]["checkpoint"] == "vision_snn"
