"""The closed loop: a baseline hover on the flight controller's estimate is stable; a network that cannot
fly (random weights) diverges and the flight ends cleanly with stable: false, when and why; estimates
reach the controller at frame end + delay, never earlier."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from spiking_attitude import models
from spiking_attitude.cli.main import main
from spiking_attitude.control import TorchStepper
from spiking_attitude.control.closed_loop import ClosedLoopConfig, fly
from spiking_attitude.control.flight_report import write_flight
from spiking_attitude.errors import InputError

FIELDS = {"stable", "estimator", "rate_hz", "delay_ms", "duration_s", "after_switch", "fc_error_vs_truth",
          "network_error_vs_truth", "latency_ms", "deadlines_missed", "divergence", "targets"}  # fmt: skip


def test_baseline_hover_on_the_flight_controller_is_stable(tmp_path):
    out = tmp_path / "fc"
    assert main(["fly", "--estimator", "fc", "--duration", "3", "--out", str(out), "--no-progress"]) == 0
    summary = json.loads((out / "flight.json").read_text())
    assert FIELDS <= set(summary)
    assert summary["stable"] and summary["divergence"] is None and summary["flown_s"] == pytest.approx(3.0)
    a = summary["after_switch"]
    assert a["max_abs_roll_deg"] < 5 and a["max_abs_pitch_deg"] < 5 and a["max_distance_from_hold_m"] < 0.3
    assert summary["fc_error_vs_truth"]["attitude"]["std"] < 2.0
    assert {"traces.png", "trajectory.png", "flight.npz"} <= set(summary["files"])


def test_a_network_that_cannot_fly_diverges_cleanly(tmp_path):
    torch.manual_seed(3)
    model = models.build("vision", resolution="quarter").eval()
    with torch.no_grad():  # a network that reports a constant roll rate of about 0.5 rad/s
        model.predictor.output.bias.add_(torch.tensor([0.0, 0.0, 0.5, 0.0]))
    config = ClosedLoopConfig(duration_s=3.0, switch_s=0.3, delay_ms=5.0, max_tilt_deg=30.0)
    result = fly(TorchStepper(model), config, {"resolution": "quarter"})
    summary = write_flight(tmp_path, result, "network:random")
    assert not summary["stable"]
    d = summary["divergence"]
    assert d["reason"] in ("tilt above the limit", "too far from the hold point")
    assert 0.3 < d["time_s"] < 3.0 and summary["flown_s"] == pytest.approx(d["time_s"])
    assert json.loads((tmp_path / "flight.json").read_text())["stable"] is False
    assert {"traces.png", "error_histograms.png", "trajectory.png"} <= set(summary["files"])
    # every estimate flown reached the controller at its frame end + 5 ms, on the next 1 ms tick
    applied = result.applied_tick >= 0
    assert applied.sum() >= 5
    lag = result.applied_tick[applied] * 1000 - result.estimates_t_end_us[applied]
    assert lag.min() >= 5000 and lag.max() < 6000
    assert summary["latency_ms"]["infer"]["p50"] > 0 and summary["deadlines_missed"] is not None


def test_bad_options_fail_before_work(tmp_path, capsys):
    with pytest.raises(InputError, match="rate-hz"):
        ClosedLoopConfig(rate_hz=300)
    assert main(["fly", "--checkpoint", "vision", "--scene", "moon", "--out", str(tmp_path / "x")]) == 2
    assert "--scene" in capsys.readouterr().err
    assert main(["fly", "--duration", "1", "--out", str(tmp_path / "y")]) == 2
    assert not (tmp_path / "y").exists()


def test_stability_summary_is_computed_from_the_logs():
    config = ClosedLoopConfig(estimator="fc", duration_s=1.0, switch_s=0.0)
    result = fly(None, config)
    assert result.stable and result.flown_ticks == 1000
    pos = result.flight.log["position"][: result.flown_ticks + 1]
    assert np.all(np.isfinite(pos)) and np.linalg.norm(pos - result.flight.hold, axis=1).max() < 0.2
