"""``experiments/gpu/paper_scale.py``: the GPU machine's one-command run, tested on the CPU.

The end-to-end test runs the script at a tiny scale (``--device cpu``, a 150 s budget, flights of
under a second) in a subprocess in which the packages the GPU machine lacks cannot be imported (a
``sitecustomize`` on ``PYTHONPATH`` blocks them, in the spawned simulator workers too), so that the
code path a GPU run takes is the one tested here, except for the CUDA-only functions of
``experiments/gpu/cuda_setup.py``. The planners, the wall-clock stop and the latency stage are also
tested directly, so that a loaded machine (where the end-to-end run cuts stages short) still checks them.
"""

from __future__ import annotations

import inspect
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
import yaml

from experiments.gpu.budget import STAGE_SHARES, Budget, StopSignals, WallClockStop, resolve_shares, run_stage
from experiments.gpu.evaluate_stage import MIN_FRAMES, choose_cap, predicted_seconds
from experiments.gpu.latency import setups_for, streaming_latency
from experiments.gpu.paper_scale import main
from experiments.gpu.report import markdown, relative_paths
from experiments.gpu.simulate_stage import (
    EXTRA_SEED_BASE,
    SAFETY,
    DataOptions,
    WaveTiming,
    capacity_s,
    choose_resolution,
    fit_timing,
    flights_that_fit,
    heldout_dataset,
    next_flights,
    pool_flights,
    simulation_device_options,
    training_dataset,
)
from experiments.gpu.train_stage import (
    StepTiming,
    plan_training,
    step_timing,
)
from experiments.gpu.train_stage import predicted_seconds as train_seconds
from spiking_attitude.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "experiments" / "configs"
#: Importable here, absent on the GPU machine (DESIGN.md section 7): blocked in the end-to-end run.
BLOCKED = (
    "dv", "dv_processing", "sinabs", "samna", "snntorch", "norse", "onnxruntime", "onnx", "nir", "nirtorch",
    "tonic", "tensorboard", "torchvision", "pytest", "hypothesis",
)  # fmt: skip
BLOCKER = f"""
# Hides packages the GPU machine lacks: the path finder answers "not found" for them, as it would there
# (importlib.util.find_spec returns None, which torch relies on, and an import fails: "No module named").
import importlib.machinery, sys
_BLOCKED = {set(BLOCKED)!r}
class _GpuMachinePathFinder(importlib.machinery.PathFinder):
    @classmethod
    def find_spec(cls, name, path=None, target=None):
        if name.partition(".")[0] in _BLOCKED:
            return None
        return importlib.machinery.PathFinder.find_spec(name, path, target)
sys.meta_path[:] = [
    _GpuMachinePathFinder if f is importlib.machinery.PathFinder else f for f in sys.meta_path
]
"""

pytestmark = pytest.mark.usefixtures("one_torch_thread")


# ----------------------------------------------------------------------------------------- budget
def test_budget_deadlines_are_cumulative_shares_and_overrides_fill_the_rest():
    clock = [100.0]
    budget = Budget(200.0, clock=lambda: clock[0])
    ends = [s.deadline_s for s in budget.stages.values()]
    assert ends == pytest.approx(
        [200.0 * sum(list(STAGE_SHARES.values())[: i + 1]) for i in range(len(ends))]
    )
    assert ends[-1] == pytest.approx(200.0)
    clock[0] += 10.0
    assert budget.left("simulate") == pytest.approx(budget.stages["simulate"].deadline_s - 10.0)
    shares = resolve_shares({"train": 0.5, "simulate": 0.2})
    assert sum(shares.values()) == pytest.approx(1.0)
    assert shares["train"] == 0.5 and shares["simulate"] == 0.2
    others = [k for k in STAGE_SHARES if k not in ("train", "simulate")]
    ratios = {k: shares[k] / STAGE_SHARES[k] for k in others}
    assert max(ratios.values()) == pytest.approx(min(ratios.values()))  # scaled alike
    for bad in ({"training": 0.5}, {"train": 1.2}, {"train": 0.6, "simulate": 0.5}):
        with pytest.raises(ValueError):
            resolve_shares(bad)


def test_run_stage_records_a_failure_and_a_partial_stage_and_goes_on():
    budget = Budget(100.0)

    def broken():
        raise RuntimeError("disk full\nmore")

    assert run_stage(budget, "simulate", broken) is None
    assert budget.stages["simulate"].status == "failed"
    assert budget.stages["simulate"].message == "RuntimeError: disk full"
    assert run_stage(budget, "train", lambda: ({"x": 1}, "cut short")) == {"x": 1}
    assert (budget.stages["train"].status, budget.stages["train"].message) == ("partial", "cut short")
    budget.external_stop = "SIGTERM"
    assert run_stage(budget, "evaluate", lambda: 1) is None
    assert budget.stages["evaluate"].status == "skipped"
    assert run_stage(budget, "report", lambda: 2, always=True) == 2


@pytest.mark.parametrize("delay_s", [-1.0, 2.0])
def test_wall_clock_stop_ends_a_real_training_cleanly(tmp_path, make_recording, delay_s):
    """The trainer turns the guard's SIGINT into a clean stop, also when the signal comes before the
    trainer's handler is installed (a deadline already past: the guard sends it again)."""
    from spiking_attitude.train import load_config, train

    make_recording("a.h5", duration_s=1.0, width=160, height=120, event_rate=5e4, seed=1)
    config = {
        "model": {"name": "vision", "options": {"resolution": "quarter", "crop": [32, 24]}},
        "data": {"train": ["a.h5"]},
        "optim": {"batch_size": 2, "max_steps": 100_000},
        "validation": {"enabled": False},
        "run": {"threads": 1, "progress": False},
    }
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(config))
    budget = Budget(60.0)
    with StopSignals(budget) as signals:
        started = time.monotonic()
        with WallClockStop(started + delay_s, signals) as guard:
            result = train(load_config(tmp_path / "c.yaml"), tmp_path / "run")
        elapsed = time.monotonic() - started
    assert guard.fired and result.status == "interrupted" and result.signal_name == "SIGINT"
    assert budget.external_stop is None  # our own signal is not an operator's
    assert result.last.is_file() and 0 < result.progress.step < 100_000
    assert elapsed < max(delay_s, 0.0) + 120.0  # a runaway would train 100000 steps


def test_a_warm_up_cut_by_the_deadline_is_the_result(tmp_path, make_recording):
    """When earlier stages leave the training stage too little time, the warm-up is stopped on time
    and its steps are the stage's result (interrupted, its last.pt), not a failure."""
    from experiments.gpu.train_stage import TrainOptions, train_recipe

    files = [
        str(make_recording(f"{name}.h5", duration_s=1.0, width=160, height=120, event_rate=5e4, seed=i))
        for i, name in enumerate(("train", "val"))
    ]
    options = TrainOptions(device="cpu", threads=1, batch_size=2, warmup_steps=100_000, progress=False)
    budget = Budget(60.0)
    with StopSignals(budget) as signals:
        result = train_recipe(
            "cpu",
            "quarter",
            files[:1],
            files[1:],
            options,
            tmp_path / "train",
            time.monotonic() + 8.0,
            signals,
        )
    assert result.status == "interrupted" and result.stopped_by_guard and result.steps >= 1
    assert "ran out during the warm-up" in result.message and Path(result.last).is_file()
    assert result.plan is None and budget.external_stop is None


# -------------------------------------------------------------------------------------- simulation
def test_wave_planning_fits_the_time_left():
    timing = WaveTiming(overhead_s=2.0, wall_per_sim_s=3.0, job_s=1.0)
    assert flights_that_fit(100.0, timing, 16, 20.0, 5.0) == (16, 20.0)
    n, duration = flights_that_fit(50.0, timing, 16, 20.0, 5.0)
    assert n == 16 and 5.0 <= duration < 20.0
    assert SAFETY * timing.wave_s(duration) <= 50.0 + 1e-9
    assert flights_that_fit(10.0, timing, 16, 20.0, 5.0) == (0, 0.0)
    left, total = 200.0, 0.0  # capacity is the sum of the waves that fit one after the other
    while (wave := flights_that_fit(left, timing, 4, 20.0, 5.0))[0]:
        total += wave[0] * wave[1]
        left -= SAFETY * timing.wave_s(wave[1])
    assert capacity_s(200.0, timing, 4, 20.0, 5.0) == pytest.approx(total) and total > 0


def test_fit_timing_separates_the_per_flight_cost_from_the_rate():
    jobs = [(d, 5.0 + 2.0 * d) for d in (10.0, 10.0, 15.0, 20.0)]
    timing = fit_timing(jobs, wave_wall_s=48.0, previous=None)
    assert timing.job_s == pytest.approx(5.0) and timing.wall_per_sim_s == pytest.approx(2.0)
    assert timing.overhead_s == pytest.approx(48.0 - 45.0)
    same = fit_timing([(20.0, 44.0), (20.0, 46.0)], 47.0, previous=timing)  # equal lengths: job_s kept
    assert same.job_s == pytest.approx(5.0) and same.wall_per_sim_s == pytest.approx((46.0 - 5.0) / 20.0)


def test_resolution_falls_back_to_quarter_only_when_half_makes_too_little():
    assert choose_resolution("auto", 100.0, 400.0, 300.0)[0] == "half"
    resolution, reason = choose_resolution("auto", 40.0, 100.0, 300.0)
    assert resolution == "quarter" and "140 s" in reason
    assert choose_resolution("half", 0.0, 0.0, 300.0)[0] == "half"
    assert choose_resolution("quarter", 1e4, 1e4, 300.0)[0] == "quarter"


def test_dataset_configs_are_read_from_the_shipped_files_and_trimmed():
    options = DataOptions(CONFIGS / "dataset_heldout.yaml", CONFIGS / "dataset_recipe_cpu.yaml")
    full = heldout_dataset(options)
    shipped = yaml.safe_load((CONFIGS / "dataset_heldout.yaml").read_text())
    assert set(full.splits) == set(shipped["splits"]) and full.resolution == "half"
    trimmed = heldout_dataset(
        DataOptions(options.heldout_config, options.train_pool, heldout_per_split=1, heldout_duration_s=0.6)
    )
    assert set(trimmed.splits) == set(full.splits)
    assert len(trimmed.jobs) == len(full.splits) and {j.duration_s for j in trimmed.jobs} == {0.6}
    assert trimmed.name != full.name  # a trimmed set never passes for the held-out set
    pool_raw, pool, val = pool_flights(options)
    pool_yaml = yaml.safe_load((CONFIGS / "dataset_recipe_cpu.yaml").read_text())
    assert [f["seed"] for f in pool] == pool_yaml["splits"]["train"][0]["seeds"]
    flights = next_flights(pool, len(pool) - 1, 2, 7.0)
    assert flights[0]["seed"] == pool[-1]["seed"] and flights[1]["seed"] == EXTRA_SEED_BASE + len(pool)
    config = training_dataset(pool_raw, "half", flights, val, str(options.train_pool))
    assert config.resolution == "half" and set(config.splits) == {"val", "train"}
    assert {j.duration_s for j in config.jobs if j.split == "train"} == {7.0}
    assert all(j.envelope == pool[0]["envelope"] or j.envelope for j in config.jobs)


def test_simulation_device_is_cpu_unless_the_simulator_has_a_device_argument():
    from spiking_attitude.sim.dataset import generate_dataset

    assert simulation_device_options("cpu") == {}
    if "device" in inspect.signature(generate_dataset).parameters:
        assert simulation_device_options("cuda") == {"device": "cuda"}
    else:
        with pytest.raises(InputError, match="no GPU path"):
            simulation_device_options("cuda")


# ---------------------------------------------------------------------------------------- training
def test_training_plan_fills_the_time_and_no_more():
    timing = StepTiming(startup_s=5.0, step_s=0.1, epoch_start_s=0.5)
    plan = plan_training(100.0, timing, batches_per_epoch=100, val_frames=[2000, 2000], val_fps=10000.0)
    assert plan.val_max_frames is None  # 0.4 s per validation fits in its share
    assert plan.predicted_s <= 90.0 < train_seconds(plan.max_steps + 1, timing, 100, 0.4)
    assert plan.predicted_s == pytest.approx(train_seconds(plan.max_steps, timing, 100, 0.4))
    assert plan.validations == plan.max_steps // 100 + 1 and plan.max_steps > 500
    slow = plan_training(100.0, timing, 100, [20000, 20000], val_fps=100.0)
    assert slow.val_max_frames is not None and slow.val_max_frames >= 100
    val_s = 2 * slow.val_max_frames / 100.0
    assert slow.predicted_s <= 90.0 < train_seconds(slow.max_steps + 1, timing, 100, val_s)
    assert slow.max_steps < plan.max_steps


def test_step_timing_reads_the_warm_up_log():
    rows = [{"kind": "train", "step": str(s), "wall_s": str(w)} for s, w in ((5, 3.0), (10, 3.5), (15, 4.0))]
    timing = step_timing(rows, call_s=10.0)
    assert timing.step_s == pytest.approx(0.1)
    assert timing.epoch_start_s == pytest.approx(3.0 - 0.5)
    assert timing.startup_s == pytest.approx(6.0)


# -------------------------------------------------------------------------------------- evaluation
def test_evaluation_cap_fits_or_is_the_floor():
    lengths = [[3000, 3000], [2000]]
    assert choose_cap(lengths, 100.0, fps=1000.0, overhead_s=2.0) is None
    cap = choose_cap(lengths, 6.0, fps=1000.0, overhead_s=1.0)
    assert MIN_FRAMES <= cap < 3000 and predicted_seconds(lengths, cap, 1000.0, 1.0) <= 6.0 * 0.9
    assert predicted_seconds(lengths, cap + 1, 1000.0, 1.0) > 6.0 * 0.9
    assert choose_cap(lengths, 0.5, fps=1000.0, overhead_s=1.0) == MIN_FRAMES


# ----------------------------------------------------------------------------------------- latency
def test_streaming_latency_on_the_cpu_has_no_graphs_and_compares_set_ups():
    device = torch.device("cpu")
    assert [s.name for s in setups_for(device)] == ["fp32", "bf16"]
    results, note = streaming_latency(
        "quarter", device, time.monotonic() + 30.0, variants=("vision", "vision_gyro"),
        min_steps=3, max_steps=4, warmup_steps=2,
    )  # fmt: skip
    assert note == ""
    for name in ("vision", "vision_gyro"):
        setups = results["variants"][name]["setups"]
        assert set(setups) == {"fp32", "bf16"}
        for r in setups.values():
            assert 3 <= r["steps"] <= 4 and 0 < r["median_ms"] <= r["p99_ms"]
            assert r["meets_200hz"] == (r["median_ms"] <= 5.0)
        deviation = results["variants"][name]["max_deviation"]["bf16_vs_fp32"]
        assert math.isfinite(deviation["attitude_deg"]) and deviation["attitude_deg"] < 5.0
    past, note = streaming_latency("quarter", device, time.monotonic() - 1.0, variants=("vision",))
    assert past["variants"] == {} and "vision" in note


# ------------------------------------------------------------------------------------------ report
def test_report_paths_are_relative_and_a_failed_stage_shows(tmp_path):
    data = relative_paths(
        {"a": [str(tmp_path / "x" / "y.pt")], "b": "elsewhere", "c": float("nan")}, tmp_path
    )
    assert data == {"a": [os.path.join("x", "y.pt")], "b": "elsewhere", "c": None}
    budget = Budget(100.0)
    run_stage(budget, "simulate", lambda: 1 / 0)
    text = markdown({"status": "failed stages: simulate", "elapsed_s": 3.0, "budget_s": 100.0,
                     "stages": budget.records(), "device": {"device": "cpu"}, "cores": 2})  # fmt: skip
    assert "| simulate | 32 % |" in text and "failed | ZeroDivisionError" in text


def test_bad_options_fail_before_any_work(tmp_path, capsys):
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("do not delete")
    started = time.monotonic()
    assert main(["--out", str(foreign), "--device", "cpu"]) == 2
    assert "an earlier paper-scale run" in capsys.readouterr().err
    assert (foreign / "thesis.tex").read_text() == "do not delete"
    if not torch.cuda.is_available():
        assert main(["--out", str(tmp_path / "o"), "--device", "cuda"]) == 2
        assert "--device" in capsys.readouterr().err
    assert main(["--out", str(tmp_path / "o"), "--device", "cpu", "--recipes", "nope"]) == 2
    assert "--recipes" in capsys.readouterr().err
    assert main(["--out", str(tmp_path / "o"), "--device", "cpu", "--shares", "train=2"]) == 2
    assert time.monotonic() - started < 30.0 and not (tmp_path / "o").exists()


# ---------------------------------------------------------------------------------------- end to end
def _gpu_machine_env(tmp_path: Path) -> dict[str, str]:
    site = tmp_path / "gpu_machine_site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(BLOCKER)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(PYTHONPATH=os.pathsep.join([str(site), str(ROOT)]), OMP_NUM_THREADS="1", PYTHON=sys.executable)
    return env


def test_the_gpu_machine_lacks_what_is_blocked(tmp_path):
    import importlib.util

    installed = [name for name in BLOCKED if importlib.util.find_spec(name) is not None]
    assert {"sinabs", "snntorch", "norse", "onnxruntime", "nir", "tonic"} <= set(installed)  # here, yes
    code = (
        "import importlib.util\n"
        f"found = [n for n in {installed!r} if importlib.util.find_spec(n) is not None]\n"
        "assert not found, found\n"
        "import spiking_attitude.train, spiking_attitude.sim.dataset, numba, h5py\n"
        "import sinabs\n"
    )
    run = subprocess.run(
        [sys.executable, "-c", code], env=_gpu_machine_env(tmp_path), capture_output=True, text=True
    )
    assert run.returncode != 0 and "No module named 'sinabs'" in run.stderr, run.stderr


@pytest.mark.slow
def test_paper_scale_runs_end_to_end_on_the_cpu_within_its_budget(tmp_path):
    out, export, budget_s = tmp_path / "run", tmp_path / "export", 150.0
    command = [
        "bash", str(ROOT / "experiments" / "gpu" / "paper_scale.sh"), "--out", str(out),
        "--device", "cpu", "--budget-s", str(budget_s), "--cores", "2", "--threads", "1",
        "--heldout-per-split", "1", "--heldout-duration-s", "0.6",
        "--val-flights", "1", "--val-flight-s", "0.6",
        "--train-flight-s", "1", "--max-train-flights", "3", "--batch-size", "2", "--min-train-s", "0",
        "--latency-steps", "3", "5", "--latency-warmup", "2", "--export", str(export),
        "--shares", "simulate=0.2", "train=0.3", "evaluate=0.27", "latency=0.12",
    ]  # fmt: skip
    started = time.monotonic()
    run = subprocess.run(
        command, env=_gpu_machine_env(tmp_path), capture_output=True, text=True, cwd=tmp_path
    )
    wall = time.monotonic() - started
    assert (out / "report.json").is_file(), run.stderr[-4000:]
    report = json.loads((out / "report.json").read_text())
    stages = {s["name"]: s for s in report["stages"]}
    assert list(stages) == list(STAGE_SHARES)
    # The budget: every stage printed its share, and the run ended by its budget with a little slack
    # (one evaluation call or training step started in time may end after its stage's deadline).
    # A CPU-starved run (this shared 2-core machine at a load of 10+, the test at nice 10: under half
    # a core on average) cannot hold a wall-clock budget with fixed-size work such as the first
    # simulation wave or one evaluation call: the later stages find their time gone. Then the run must
    # still end with its report, nothing may run away (3x the budget), and a stage may only fail for
    # want of time (no training step fitted). The hard stop of training is tested exactly by
    # test_wall_clock_stop_ends_a_real_training_cleanly.
    for name in STAGE_SHARES:
        assert f"== {name}: " in run.stderr
    starved = report["cpu_s"] < 0.5 * report["elapsed_s"]
    limit = budget_s * (3.0 if starved else 1.2)
    assert report["elapsed_s"] <= limit and wall <= limit + 15.0, (report["cpu_s"], report["elapsed_s"])
    failed = {name for name, s in stages.items() if s["status"] == "failed"}
    if not starved or not failed:
        assert run.returncode == 0 and not failed, run.stderr[-4000:]
    else:
        assert run.returncode == 1 and failed == {"train"}, run.stderr[-4000:]
        assert "no training step before the stage's deadline" in stages["train"]["message"]
    assert all(s["status"] in ("ok", "partial", "failed") for s in stages.values())
    # data: held-out set trimmed, flights at half resolution
    sim = report["simulation"]
    assert sim["resolution"] == "half" and 1 <= len(sim["train"]) <= 3 and len(sim["val"]) == 1
    assert set(sim["heldout"]) == {"test_arena", "test_office", "test_outdoor", "test_poster"}
    assert all((out / f).is_file() for files in sim["heldout"].values() for f in files)
    assert not any(os.path.isabs(f) for f in sim["train"])
    models = (report["evaluation"] or {}).get("models", {})
    for entry in models.values():  # whatever was evaluated: figures against the mean-label reference
        for figures in entry["splits"].values():
            assert figures["attitude_rmse_deg"] > 0 and figures["reference_attitude_rmse_deg"] > 0
            assert figures["n_frames"] > 0
    latency = report["latency"] or {"variants": {}}
    if stages["latency"]["status"] == "ok":
        assert set(latency["variants"]) == {
            "vision",
            "vision_motor",
            "vision_gyro",
            "vision_ff",
            "vision_snn",
        }
    for variant in latency["variants"].values():
        assert set(variant["setups"]) == {"fp32", "bf16"}
        assert all(r["median_ms"] > 0 for r in variant["setups"].values())
    assert "## Stages" in run.stdout
    if "train" in failed:
        return
    # training: planned from the warm-up (or cut during it), AMP bfloat16 and channels-last, the recipe
    # file extended, not copied
    cpu = report["training"]["cpu"]
    assert cpu["status"] in ("finished", "interrupted") and cpu["steps"] >= 1
    # The plan comes from a 3-step warm-up; on a shared machine whose load changes during the run it
    # may be optimistic, and then the wall-clock guard (and nothing else) must stop the run cleanly
    # with its last.pt (the trainer's own contract). A starved run may also be cut in the warm-up.
    if cpu["status"] == "interrupted" and not starved:
        assert cpu["stopped_by_guard"], (cpu["message"], cpu.get("plan"), cpu.get("timing"))
        assert (out / cpu["last"]).is_file()
    config = yaml.safe_load((out / cpu["config"]).read_text())
    assert config["extends"].endswith("recipes/cpu.yaml") and "lr" not in config.get("optim", {})
    assert config["run"]["amp"] and config["run"]["amp_dtype"] == "bfloat16"
    assert config["run"]["channels_last"]
    if cpu["status"] == "finished":
        assert cpu["plan"]["max_steps"] >= 1 and cpu["timing"]["step_s"] > 0
        assert (out / cpu["run_dir"] / "best.pt").is_file()
    # evaluation: the new estimator on the first held-out split at least, beside the shipped one
    if not starved or stages["evaluate"]["status"] == "ok":  # starved: the stage may get no time at all
        assert "vision_half_cpu" in models and "shipped_vision" in models
    if not starved:
        assert "test_arena" in models["vision_half_cpu"]["splits"]
        assert (out / "eval" / "vision_half_cpu" / "test_arena" / "metrics.json").is_file()
        assert latency["variants"], "no variant timed"
        assert "streaming step, batch 1" in run.stdout and "## Held-out evaluation" in run.stdout
    # export: what a device machine's $OUT brings back
    exported = sorted(p.name for p in export.iterdir())
    assert len(exported) <= 8 and {"report.md", "report.json", "vision_half_cpu.pt"} <= set(exported)
    from spiking_attitude import load_checkpoint

    model = load_checkpoint(export / "vision_half_cpu.pt")
    assert tuple(model.input_shape) == (2, 240, 320)
