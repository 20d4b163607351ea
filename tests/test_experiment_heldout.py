"""``experiments/evaluate_heldout.py``: every estimator on every held-out split, beside the mean label,
with issue 13's targets marked."""

from __future__ import annotations

import json

import pytest
import yaml

from experiments.evaluate_heldout import check_targets, main

pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture
def heldout(tmp_path, make_recording):
    folder = tmp_path / "heldout"
    for split, seed in (("test_arena", 1), ("test_office", 2)):
        (folder / split).mkdir(parents=True)
        make_recording(f"heldout/{split}/{split}_{seed}.h5", duration_s=0.6, width=160, height=120,
                       event_rate=3e4, seed=seed)  # fmt: skip
    (folder / "splits.yaml").write_text(
        yaml.safe_dump(
            {"test_arena": ["test_arena/test_arena_1.h5"], "test_office": ["test_office/test_office_2.h5"]}
        )
    )
    return folder


def _tiny_checkpoint(tmp_path, make_recording):
    from spiking_attitude.train import load_config, train

    train_file = make_recording("train.h5", duration_s=1.2, width=160, height=120, event_rate=3e4, seed=5)
    config = {
        "model": {"name": "vision", "options": {"resolution": "quarter", "crop": [32, 24]}},
        "data": {"train": [str(train_file)]},
        "optim": {"batch_size": 2, "max_steps": 2},
        "validation": {"enabled": False},
        "run": {"threads": 1, "progress": False},
    }
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(config))
    train(load_config(path), tmp_path / "run")
    return tmp_path / "run" / "last.pt"


def test_every_split_is_scored_and_the_table_marks_targets(tmp_path, heldout, make_recording, capsys):
    checkpoint = _tiny_checkpoint(tmp_path, make_recording)
    out = tmp_path / "out"
    assert main([str(checkpoint), "--data", str(heldout), "--out", str(out), "--no-progress"]) == 0
    document = json.loads((out / "heldout.json").read_text())
    rows = document["estimators"]["run"]["sets"]
    assert set(rows) == {"test_arena", "test_office"}
    for split, row in rows.items():
        metrics = json.loads((out / "run" / split / "metrics.json").read_text())
        assert row["attitude_rmse_deg"] == metrics["attitude_rmse_deg"]
        assert row["rate_ratio"] == pytest.approx(
            metrics["rate_rmse_dps"] / metrics["reference"]["rate_rmse_dps"]
        )
        assert row["targets"]["attitude_ratio"]["limit"] == {"test_arena": 0.30, "test_office": 0.6}[split]
    table = (out / "heldout.md").read_text()
    assert "| `run` | test_arena |" in table and ("met <= 0.3" in table or "MISSED <= 0.3" in table)
    # a rerun keeps the evaluations of an unchanged checkpoint
    before = (out / "run" / "test_arena" / "metrics.json").stat().st_mtime_ns
    assert main([str(checkpoint), "--data", str(heldout), "--out", str(out), "--no-progress"]) == 0
    assert (out / "run" / "test_arena" / "metrics.json").stat().st_mtime_ns == before


def test_targets_by_model_and_split():
    row = {"attitude_ratio": 0.29, "attitude_rmse_deg": 1.6, "rate_ratio": 0.3}
    marks = check_targets("vision", "test_arena", row)
    assert marks["attitude_ratio"]["met"] and not marks["attitude_rmse_deg"]["met"]
    assert not marks["rate_ratio"]["met"]
    assert check_targets("vision", "test_outdoor", row) == {}  # outdoor: reported, no target
    assert set(check_targets("vision_snn", "test_arena", row)) == {"attitude_ratio", "rate_ratio"}


def test_a_missing_dataset_is_one_error_line(tmp_path, capsys):
    assert main(["vision", "--data", str(tmp_path / "nothing"), "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_labels_name_runs_by_folder_and_other_files_by_name():
    """A run's best.pt / last.pt is its folder; two kept files of one folder stay two rows."""
    from pathlib import Path

    from experiments.evaluate_heldout import checkpoint_label

    assert checkpoint_label("vision", Path("/pkg/pretrained/vision.pt")) == "vision"
    assert checkpoint_label("runs/a/best.pt", Path("runs/a/best.pt")) == "a"
    assert checkpoint_label("runs/a/last.pt", Path("runs/a/last.pt")) == "a"
    kept = [Path("experiments/init/vision_2026-12-23.pt"), Path("experiments/init/vision_snn_2026-12-23.pt")]
    assert [checkpoint_label(str(p), p) for p in kept] == ["vision_2026-12-23", "vision_snn_2026-12-23"]
