"""``experiments/study_results.py``: a finished study collected into a results JSON, the report rendered
from it, the findings' verdicts, and the committed ``docs/results.md`` being what the committed JSON
renders."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from experiments import run_study
from experiments.study_results import (
    MIN_SEEDS,
    RESOLUTION_FINDINGS,
    TABLE1_FINDINGS,
    Finding,
    finding_outcome,
    main,
)

ROOT = Path(__file__).resolve().parents[1]


def _runs(network: str, values: list[float], figure: str = "attitude_rmse_deg") -> list[dict]:
    return [
        {"network": network, "seed": s, "test": {"arena": {"fc": {figure: v}}}} for s, v in enumerate(values)
    ]


HIGHER = Finding("FF worse", "vision_ff", "higher", "vision", "attitude_rmse_deg")
SIMILAR = Finding("motor same", "vision_motor", "similar", "vision", "attitude_rmse_deg")


def test_a_finding_is_reproduced_only_with_enough_seeds_and_ranges_apart():
    apart = {"vision_ff": _runs("vision_ff", [3.0, 3.2, 3.1]), "vision": _runs("vision", [2.0, 2.2, 2.1])}
    assert finding_outcome(HIGHER, apart).startswith("reproduced over 3 seeds")
    overlapping = {
        "vision_ff": _runs("vision_ff", [3.0, 2.1, 3.1]),
        "vision": _runs("vision", [2.0, 2.2, 2.1]),
    }
    assert finding_outcome(HIGHER, overlapping).startswith("not reproduced (the ranges overlap)")
    reversed_ = {"vision_ff": _runs("vision_ff", [1.0, 1.1, 1.2]), "vision": _runs("vision", [2.0, 2.2, 2.1])}
    assert finding_outcome(HIGHER, reversed_).startswith("not reproduced (the other way)")
    one_seed = {"vision_ff": _runs("vision_ff", [3.0]), "vision": _runs("vision", [2.0, 2.2, 2.1])}
    line = finding_outcome(HIGHER, one_seed)
    assert line.startswith(f"not yet a finding (1 seed, {MIN_SEEDS} needed): higher (as in the paper)")
    assert "paper 2.17 against 1.51" in line and "ours 3.00 against 2.10 [2.00-2.20]" in line
    assert "not testable here: `vision_ff` was not run" == finding_outcome(
        HIGHER, {"vision": apart["vision"]}
    )


def test_about_the_same_is_reproduced_where_the_ranges_overlap():
    overlap = {
        "vision_motor": _runs("vision_motor", [2.0, 2.3, 2.1]),
        "vision": _runs("vision", [2.2, 2.4, 2.5]),
    }
    assert finding_outcome(SIMILAR, overlap).startswith("reproduced (the ranges overlap)")
    apart = {
        "vision_motor": _runs("vision_motor", [3.0, 3.3, 3.1]),
        "vision": _runs("vision", [2.2, 2.4, 2.5]),
    }
    assert finding_outcome(SIMILAR, apart).startswith("not reproduced (the ranges are apart)")
    one = {"vision_motor": _runs("vision_motor", [2.05]), "vision": _runs("vision", [2.0])}
    assert "similar (as in the paper)" in finding_outcome(SIMILAR, one)
    far = {"vision_motor": _runs("vision_motor", [2.5]), "vision": _runs("vision", [2.0])}
    assert "higher (not as in the paper)" in finding_outcome(SIMILAR, far)


def test_every_table1_finding_names_networks_of_the_paper():
    from experiments.study_results import PAPER_TABLE1

    for finding in TABLE1_FINDINGS:
        assert finding.a in PAPER_TABLE1 and finding.b in PAPER_TABLE1
        assert finding.relation in ("higher", "lower", "similar")


def _collect(study_dir: Path, study_file: Path, kind: str, dest: Path) -> list[str]:
    return ["collect", str(study_dir), "--study", str(study_file), "--kind", kind, "--out", str(dest)]


@pytest.fixture
def finished_study(tmp_path, tiny_study_base, one_torch_thread):
    spec = {
        "name": "tiny_table1",
        "description": "two networks",
        "base": tiny_study_base.name,
        "common": {"optim": {"max_steps": 3}},
        "runs": {"vision": {}, "vision_ff": {"model": {"name": "vision_ff"}}},
        "test": {"arena": "s2.h5"},
        "max_frames": 60,
        "threads": 1,
        "labels": ["fc", "gt"],
    }
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(spec))
    out = tmp_path / "study"
    assert run_study.main([str(path), "--out", str(out), "--no-progress"]) == 0
    return path, out


@pytest.mark.slow
def test_a_finished_study_is_collected_and_rendered_and_checked(tmp_path, finished_study, capsys):
    path, out = finished_study
    results_dir = tmp_path / "results"
    assert main(_collect(out, path, "table1", results_dir / "table1.json")) == 0
    text = (results_dir / "table1.json").read_text()
    results = json.loads(text)
    assert {r["network"] for r in results["runs"]} == {"vision", "vision_ff"}
    assert f'"{tmp_path}' not in text and f" {tmp_path}" not in text  # no absolute paths
    study = json.loads((out / "study.json").read_text())
    vision = next(r for r in results["runs"] if r["network"] == "vision")
    assert (
        vision["test"]["arena"]["fc"]["attitude_rmse_deg"]
        == study["runs"]["vision"]["test"]["arena"]["fc"]["attitude_rmse_deg"]
    )
    assert vision["seed"] == 0 and vision["trained_steps"] == 3 and "gt" in vision["test"]["arena"]

    doc = tmp_path / "doc.md"
    doc.write_text(
        "# Results\n\n<!-- results: table1 -->\nstale\n<!-- end results: table1 -->\n\nhand-written\n"
    )
    assert main(["render", "--doc", str(doc), "--results", str(results_dir), "--check"]) == 1
    assert main(["render", "--doc", str(doc), "--results", str(results_dir)]) == 0
    rendered = doc.read_text()
    assert "stale" not in rendered and rendered.endswith("hand-written\n")
    figure = vision["test"]["arena"]["fc"]["attitude_rmse_deg"]
    assert f"| Vision (`vision`) | 1 | 1.51 / 0.27 | 10.65 / 2.57 | {figure:.2f} (" in rendered
    assert (
        "Memory matters: VisionFF's attitude error is higher than Vision's: not yet a finding (1 seed"
        in rendered
    )
    assert main(["render", "--doc", str(doc), "--results", str(results_dir), "--check"]) == 0
    doc.write_text(rendered.replace(f"{figure:.2f} (", "9.99 ("))
    assert main(["render", "--doc", str(doc), "--results", str(results_dir), "--check"]) == 1

    # a run still training (fewer steps than its config plans) is refused, not collected
    config_path = out / "runs" / "vision_ff" / "config.yaml"
    config = yaml.safe_load(config_path.read_text())
    config["optim"]["max_steps"] = 10
    config_path.write_text(yaml.safe_dump(config))
    capsys.readouterr()
    assert main(_collect(out, path, "table1", tmp_path / "t.json")) == 2
    err = capsys.readouterr().err
    assert "vision_ff" in err and "trained_steps" in err and "a finished run (10 steps)" in err
    assert not (tmp_path / "t.json").exists()


def test_a_block_without_its_results_file_is_refused(tmp_path, capsys):
    doc = tmp_path / "doc.md"
    doc.write_text("<!-- results: table1 -->\n\n<!-- end results: table1 -->\n")
    assert main(["render", "--doc", str(doc), "--results", str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err
    assert "table1.json" in err and "no such file" in err
    assert doc.read_text() == "<!-- results: table1 -->\n\n<!-- end results: table1 -->\n"  # untouched


def test_a_study_folder_without_study_json_is_refused_naming_it(tmp_path, capsys):
    study = tmp_path / "s.yaml"
    study.write_text(
        yaml.safe_dump({"name": "x", "base": "b.yaml", "runs": {"a": {}}, "test": {"arena": "*.h5"}})
    )
    assert (
        main(
            [
                "collect",
                str(tmp_path / "empty"),
                "--study",
                str(study),
                "--kind",
                "table1",
                "--out",
                str(tmp_path / "t.json"),
            ]
        )
        == 2
    )
    assert "study.json" in capsys.readouterr().err and not (tmp_path / "t.json").exists()


def test_a_block_without_its_end_marker_is_refused(tmp_path, capsys):
    doc = tmp_path / "doc.md"
    doc.write_text("<!-- results: table1 -->\nno end\n")
    assert main(["render", "--doc", str(doc), "--results", str(tmp_path)]) == 2
    assert "<!-- end results: table1 -->" in capsys.readouterr().err


def test_the_committed_results_page_is_what_the_committed_results_render():
    doc = ROOT / "docs" / "results.md"
    assert "<!-- results: table1 -->" in doc.read_text()
    assert main(["render", "--doc", str(doc), "--check"]) == 0


def _scene_runs(variant: str, per_scene: dict[str, list[float]]) -> list[dict]:
    seeds = len(next(iter(per_scene.values())))
    return [
        {
            "variant": variant,
            "network": "vision",
            "seed": s,
            "test": {scene: {"fc": {"attitude_rmse_deg": values[s]}} for scene, values in per_scene.items()},
        }
        for s in range(seeds)
    ]


def test_the_relative_increase_from_the_training_scene_is_a_figure_of_its_own():
    from experiments.study_results import FOV_FINDINGS

    grows_less = next(f for f in FOV_FINDINGS if f.figure.endswith("_increase") and f.test_set == "poster")
    # the crop is worse everywhere but grows less from the arena (0.2) than the full view (1.0)
    grouped = {
        "crop": _scene_runs("crop", {"arena": [3.0, 3.1, 3.2], "poster": [3.6, 3.72, 3.84]}),
        "full": _scene_runs("full", {"arena": [1.0, 1.1, 1.2], "poster": [2.0, 2.2, 2.4]}),
    }
    line = finding_outcome(grows_less, grouped)
    assert line.startswith("reproduced over 3 seeds: ours 0.20 [0.20-0.20] against 1.00 [1.00-1.00]")
    assert "paper" not in line  # the paper's Fig. 5 gives no numbers to quote
    poster_wins = next(
        f
        for f in FOV_FINDINGS
        if f.test_set == "poster" and f.relation == "lower" and f.figure == "attitude_rmse_deg"
    )
    assert finding_outcome(poster_wins, grouped).startswith("not reproduced (the other way)")
    assert finding_outcome(poster_wins, {"full": grouped["full"]}) == "not testable here: `crop` was not run"


@pytest.mark.slow
def test_a_field_of_view_study_is_collected_rendered_with_its_plot_and_checked(
    tmp_path, tiny_study_base, one_torch_thread, capsys
):
    spec = {
        "name": "tiny_fov",
        "description": "whole view against a crop",
        "base": tiny_study_base.name,
        "common": {"optim": {"max_steps": 2}},
        "runs": {
            "full": {},
            "crop": {"model": {"options": {"crop": [16, 12]}}},
            "crop_s1": {"model": {"options": {"crop": [16, 12]}}, "run": {"seed": 1}},
            "crop_ff": {"model": {"name": "vision_ff", "options": {"crop": [16, 12]}}},
        },
        "test": {"arena": "s2.h5", "poster": "s0.h5"},
        "max_frames": 40,
        "threads": 1,
        "labels": ["fc"],
    }
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))  # the study's order is the report's
    out = tmp_path / "study"
    assert run_study.main([str(path), "--out", str(out), "--no-progress"]) == 0
    results_dir = tmp_path / "results"
    assert main(_collect(out, path, "fov", results_dir / "fov.json")) == 0
    results = json.loads((results_dir / "fov.json").read_text())
    assert [(r["run"], r["variant"]) for r in results["runs"]] == [
        ("full", "full"),
        ("crop", "crop"),
        ("crop_s1", "crop"),  # the seed row is grouped with the row it repeats
        ("crop_ff", "crop_ff"),
    ]

    doc = tmp_path / "doc.md"
    doc.write_text("<!-- results: fov -->\n<!-- end results: fov -->\n")
    assert main(["render", "--doc", str(doc), "--results", str(results_dir)]) == 0
    rendered = doc.read_text()
    crop = [r["test"]["arena"]["fc"]["attitude_rmse_deg"] for r in results["runs"] if r["variant"] == "crop"]
    mean = sum(crop) / 2
    assert f"| `crop` | `vision`, crop 16x12 | 2 | {mean:.2f} [{min(crop):.2f}-{max(crop):.2f}] (" in rendered
    assert "| `full` | `vision`, crop 32x24 | 1 |" in rendered
    assert "![Attitude and rate RMSE per scene and row](img/fov.png)" in rendered
    assert (
        "in the arena the crop's attitude error is higher than the full view's: not yet a finding (1 seed"
        in rendered
    )
    assert (
        "in the office the crop's attitude error is higher than the full view's: "
        "not testable here: the study has no `office` test set" in rendered
    )
    plot = tmp_path / "img" / "fov.png"
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["render", "--doc", str(doc), "--results", str(results_dir), "--check"]) == 0
    plot.unlink()
    assert main(["render", "--doc", str(doc), "--results", str(results_dir), "--check"]) == 1
    assert "img/fov.png is missing" in capsys.readouterr().err


@pytest.mark.slow
def test_a_resolution_study_is_collected_with_its_correlation_curves_and_rendered(
    tmp_path, tiny_study_base, make_recording, one_torch_thread
):
    for i in range(3):  # stored at half resolution: a quarter model reads them subsampled by 2
        make_recording(f"h{i}.h5", duration_s=1.0, width=320, height=240, event_rate=1e5, seed=10 + i)
    spec = {
        "name": "tiny_resolution",
        "description": "half against quarter",
        "base": tiny_study_base.name,
        "common": {"optim": {"max_steps": 2}, "data": {"train": ["h0.h5"], "val": ["h1.h5"]}},
        "runs": {
            "half": {"model": {"options": {"resolution": "half"}}},
            "quarter": {},
            "quarter_s1": {"run": {"seed": 1}},
        },
        "test": {"arena": "h2.h5"},
        "max_frames": 40,
        "threads": 1,
        "labels": ["fc"],
    }
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    out = tmp_path / "study"
    assert run_study.main([str(path), "--out", str(out), "--no-progress"]) == 0
    results_dir = tmp_path / "results"
    assert main(_collect(out, path, "resolution", results_dir / "resolution.json")) == 0
    results = json.loads((results_dir / "resolution.json").read_text())
    assert [(r["run"], r["variant"], r["options"]["resolution"]) for r in results["runs"]] == [
        ("half", "half", "half"),
        ("quarter", "quarter", "quarter"),
        ("quarter_s1", "quarter", "quarter"),
    ]
    half = results["runs"][0]
    curves = half["correlation"]
    assert curves["shift_ms"][0] == -100.0 and curves["shift_ms"][-1] == 200.0  # the paper's search range
    assert len(curves["attitude"]["roll"]) == len(curves["shift_ms"]) == len(curves["rate"]["pitch"])
    # the curve's maximum is where the evaluation put the delay (one computation, two places)
    roll = curves["attitude"]["roll"]
    delay = half["test"]["arena"]["fc"]["per_axis"]["roll"]["delay_ms"]["attitude"]
    if delay is not None:
        best = max(range(len(roll)), key=lambda i: -2.0 if roll[i] is None else roll[i])
        assert curves["shift_ms"][best] == delay
    assert results["scale"]["budget"] is None and half["throughput"]["steps"] == 2

    doc = tmp_path / "doc.md"
    doc.write_text("<!-- results: resolution -->\n<!-- end results: resolution -->\n")
    assert main(["render", "--doc", str(doc), "--results", str(results_dir)]) == 0
    rendered = doc.read_text()
    assert (
        "2 optimiser steps per run (from scratch; the same steps for every row, not the same CPU" in rendered
    )
    assert "half and quarter resolution (per row)" in rendered
    assert "| `quarter` | quarter, 160x120 | 2 |" in rendered and "| `half` | half, 320x240 | 1 |" in rendered
    assert "![Correlation against time shift per row](img/resolution.png)" in rendered
    later = "Quarter resolution predicts later: its attitude delay is longer than half's: "
    assert later + "not yet a finding (1 seed" in rendered or later + "not testable here" in rendered
    assert "full's attitude error about half's: not testable here: `full` was not run" in rendered
    assert (tmp_path / "img" / "resolution.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["render", "--doc", str(doc), "--results", str(results_dir), "--check"]) == 0


def test_a_delay_figure_is_the_mean_of_roll_and_pitch_and_decides_a_finding():
    def runs(variant: str, delays: list[tuple[float, float]]) -> list[dict]:
        return [
            {
                "network": "vision",
                "seed": seed,
                "test": {
                    "arena": {
                        "fc": {
                            "per_axis": {
                                "roll": {"delay_ms": {"attitude": roll, "rate": 0.0}},
                                "pitch": {"delay_ms": {"attitude": pitch, "rate": 0.0}},
                            }
                        }
                    }
                },
            }
            for seed, (roll, pitch) in enumerate(delays)
        ]

    later = RESOLUTION_FINDINGS[0]
    assert later.figure == "attitude_delay_ms" and (later.a, later.relation, later.b) == (
        "quarter",
        "higher",
        "half",
    )
    grouped = {
        "quarter": runs("quarter", [(20.0, 30.0), (25.0, 35.0), (30.0, 30.0)]),
        "half": runs("half", [(5.0, 5.0), (0.0, 10.0), (5.0, 15.0)]),
    }
    outcome = finding_outcome(later, grouped)
    assert outcome.startswith("reproduced over 3 seeds: ours 28.3 [25.0-30.0] against 6.7 [5.0-10.0]")
    grouped["half"] = runs("half", [(5.0, 5.0), (0.0, 10.0), (25.0, 35.0)])  # one seed as late as quarter
    assert finding_outcome(later, grouped).startswith("not reproduced (the ranges overlap)")
    grouped["half"][0]["test"]["arena"]["fc"]["per_axis"]["roll"]["delay_ms"]["attitude"] = None
    assert finding_outcome(later, grouped) == "not testable here: a run's prediction is constant (no delay)"
