"""``experiments/run_study.py``: runs that extend one base, trained, evaluated and tabulated, on real
(synthetic-recording) trainings; and the shipped study files validate."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from experiments.run_study import main, read_study, resolve_test_sets, write_run_configs
from spiking_attitude.errors import InputError

pytestmark = pytest.mark.usefixtures("one_torch_thread")

STUDIES = sorted((Path(__file__).resolve().parents[1] / "experiments" / "studies").glob("*.yaml"))


@pytest.fixture
def study(tmp_path, tiny_study_base):
    spec = {
        "name": "tiny",
        "description": "two networks",
        "base": "base.yaml",
        "common": {"optim": {"max_steps": 3}},
        "runs": {"gru": {}, "ff": {"model": {"name": "vision_ff"}, "optim": {"lr": 5e-4}}},
        "test": {"held_out": "s2.h5"},
        "max_frames": 60,
        "threads": 1,
    }
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


@pytest.mark.slow
def test_a_study_trains_evaluates_and_tabulates_every_run(tmp_path, study):
    out = tmp_path / "out"
    assert main([str(study), "--out", str(out), "--no-progress"]) == 0
    document = json.loads((out / "study.json").read_text())
    assert set(document["runs"]) == {"gru", "ff"}
    ff = yaml.safe_load((out / "configs" / "ff.yaml").read_text())
    assert ff["extends"] == str(study.parent / "base.yaml") and ff["optim"] == {"max_steps": 3, "lr": 5e-4}
    recorded = yaml.safe_load((out / "runs" / "ff" / "config.yaml").read_text())
    assert recorded["model"]["name"] == "vision_ff" and recorded["optim"]["batch_size"] == 2
    for name, run in document["runs"].items():
        assert run["trained_steps"] == 3 and 1 <= run["step"] <= 3
        metrics = json.loads((out / "eval" / name / "held_out" / "metrics.json").read_text())
        figures = run["test"]["held_out"]["fc"]
        assert figures["attitude_rmse_deg"] == metrics["attitude_rmse_deg"]
        assert figures["reference"]["rate_rmse_dps"] == metrics["reference"]["rate_rmse_dps"]
        row = next(
            line for line in (out / "study.md").read_text().splitlines() if line.startswith(f"| `{name}`")
        )
        assert f"{figures['attitude_rmse_deg']:.2f} / {figures['rate_rmse_dps']:.1f}" in row
    # a rerun continues: the finished trainings return at once and the evaluations are kept
    marker = out / "eval" / "gru" / "held_out" / "metrics.json"
    before = marker.stat().st_mtime_ns
    assert main([str(study), "--out", str(out), "--no-progress"]) == 0
    assert marker.stat().st_mtime_ns == before
    # more steps: the runs continue from their last.pt and are evaluated again
    assert main([str(study), "--out", str(out), "--no-progress", "--max-steps", "4", "--only", "gru"]) == 0
    again = json.loads((out / "study.json").read_text())
    # the table holds every run with results (ff's from the first invocation)
    assert set(again["runs"]) == {"gru", "ff"} and again["runs"]["gru"]["trained_steps"] == 4
    assert again["runs"]["ff"]["trained_steps"] == 3
    assert marker.stat().st_mtime_ns != before


@pytest.mark.slow
def test_a_budget_study_sizes_runs_by_cpu_time_and_reads_validation_at_marks(tmp_path, study):
    """budget: every run's max_steps follows from its measured CPU time per step; the table reads
    the validation ratios at CPU-minute marks from metrics.csv; no test sets needed."""
    spec = yaml.safe_load(study.read_text())
    spec.pop("test")
    spec["common"] = {}
    spec["budget"] = {
        "cpu_minutes": 0.05,
        "readings": [0.025, 0.05],
        "validate_every_cpu_minutes": 0.01,
        "calibration_steps": 3,
    }
    path = tmp_path / "budget.yaml"
    path.write_text(yaml.safe_dump(spec))
    out = tmp_path / "out"
    assert main([str(path), "--out", str(out), "--no-progress"]) == 0
    document = json.loads((out / "study.json").read_text())
    for name, run in document["runs"].items():
        seconds = json.loads((out / "configs" / f"{name}.calibration.json").read_text())["seconds_per_step"]
        config = yaml.safe_load((out / "configs" / f"{name}.yaml").read_text())
        assert config["optim"]["max_steps"] == max(1, int(0.05 * 60 / seconds))
        assert config["validation"]["every_steps"] == max(1, int(0.01 * 60 / seconds))
        assert run["trained_steps"] == config["optim"]["max_steps"]
        # the throughput is the run's own: frames over its training CPU time
        t = run["throughput"]
        assert t["frames"] == t["steps"] * 2 * 10 and t["frames_per_cpu_s"] > 0
        rows = [r for r in _val_rows(out / "runs" / name) if float(r["cpu_s"]) <= 0.05 * 60 * 1.05]
        last = run["readings"]["0.05"]
        if last is not None:  # the last validation at or before the mark
            assert last["step"] == int(rows[-1]["step"])
            assert last["attitude_ratio"] == pytest.approx(float(rows[-1]["attitude_ratio"]))
        assert len(run["curve"]) == len(_val_rows(out / "runs" / name))
        assert run["test"] == {}
    table = (out / "study.md").read_text()
    assert "frames per CPU-s" in table and "at 0.05 CPU-min" in table
    assert (out / "study_curves.png").stat().st_size > 1000
    # a resumed study keeps its calibration (the configs, and so the schedules, do not change)
    before = (out / "configs" / "gru.yaml").read_text()
    assert main([str(path), "--out", str(out), "--no-progress"]) == 0
    assert (out / "configs" / "gru.yaml").read_text() == before


def test_a_seed_row_takes_the_calibration_of_the_row_it_repeats(tmp_path, study, capsys):
    """Rows that differ in run.seed alone get one measurement, so their schedules are the same."""
    spec = yaml.safe_load(study.read_text())
    spec.pop("test")
    spec["runs"]["gru_s1"] = {"run": {"seed": 1}}
    spec["budget"] = {"cpu_minutes": 0.05, "calibration_steps": 2, "readings": [0.05]}
    path = tmp_path / "seeds.yaml"
    path.write_text(yaml.safe_dump(spec))
    out = tmp_path / "out"
    configs = write_run_configs(read_study(path), path, out, None, None, calibrate=True)
    measured = capsys.readouterr().err
    assert "per step of gru\n" in measured and "per step of ff\n" in measured and "gru_s1" not in measured
    calibration = (out / "configs" / "gru.calibration.json").read_text()
    assert (out / "configs" / "gru_s1.calibration.json").read_text() == calibration
    assert configs["gru_s1"].optim.max_steps == configs["gru"].optim.max_steps
    assert (configs["gru_s1"].run.seed, configs["gru"].run.seed) == (1, 0)


def test_paths_in_a_runs_overrides_are_relative_to_the_study_file(tmp_path, study):
    spec = yaml.safe_load(study.read_text())
    spec["runs"]["ff"]["data"] = {"val": ["s2.h5"]}  # beside the study file, not beside out/configs/
    path = tmp_path / "paths.yaml"
    path.write_text(yaml.safe_dump(spec))
    configs = write_run_configs(read_study(path), path, tmp_path / "out" / "deeper", None, None)
    written = yaml.safe_load((tmp_path / "out" / "deeper" / "configs" / "ff.yaml").read_text())
    assert written["data"]["val"] == [str((tmp_path / "s2.h5").resolve())]
    assert [Path(f) for f in configs["ff"].data["val"]] == [(tmp_path / "s2.h5").resolve()]


def _val_rows(run_dir):
    from spiking_attitude.train.run_dir import read_csv_log

    return [r for r in read_csv_log(run_dir / "metrics.csv") if r["kind"] == "val"]


def test_bad_studies_are_refused_before_any_training(tmp_path, study, capsys):
    spec = yaml.safe_load(study.read_text())
    cases = {
        "runs.ff.model.name": (
            {"runs": {"ff": {"model": {"name": "resnet"}}}},
            r"ff\.yaml: field 'model\.name'",
        ),
        "test": ({"test": {"held_out": "nothing*.h5"}}, r"field 'test\.held_out': expected files matching"),
        "base": ({"base": "missing.yaml"}, r"field 'base': expected an existing training config"),
        "extends": ({"runs": {"ff": {"extends": "x.yaml"}}}, r"field 'runs\.ff\.extends'"),
        "field": ({"epochs": 3}, r"field 'epochs': expected one of the fields"),
        "labels": ({"labels": ["fc", "imu"]}, r"field 'labels\[1\]': expected one of 'fc', 'gt'"),
        "budget": (
            {"budget": {"cpu_minutes": 10, "readings": [20]}},
            r"field 'budget\.readings': expected CPU-minutes in \(0, 10\]",
        ),
        "no test": ({"test": {}}, r"field 'test': expected test sets"),
    }
    for case, (change, expected) in cases.items():
        bad = tmp_path / f"{case}.yaml"
        bad.write_text(yaml.safe_dump({**spec, **change}))
        with pytest.raises(InputError, match=expected):
            out = tmp_path / f"out_{case}"
            study_config = read_study(bad)
            resolve_test_sets(study_config, bad)
            write_run_configs(study_config, bad, out, None, None)
        assert main([str(bad), "--out", str(tmp_path / f"cli_{case}")]) == 2
        assert not (tmp_path / f"cli_{case}" / "runs").exists()  # nothing was trained
        assert capsys.readouterr().err.count("\n") == 1


@pytest.mark.parametrize("path", STUDIES, ids=lambda p: p.name)
def test_shipped_study_files_validate(path, tmp_path):
    """Every run of a shipped study is a valid training config (its data files are not checked: the
    datasets are simulated first, as each file's header says)."""
    from spiking_attitude.train import load_config

    config = read_study(path)
    configs = write_run_configs(config, path, tmp_path, None, None, check_data_files=False)
    assert set(configs) == set(config.runs)
    for written in (tmp_path / "configs").glob("*.yaml"):
        assert load_config(written, check_data_files=False).optim.max_steps is not None
