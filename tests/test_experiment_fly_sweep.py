"""experiments/fly_sweep.py: the table rows from real flight summaries, and which flights a rerun keeps."""

from __future__ import annotations

import json

from experiments import fly_sweep
from spiking_attitude.control.closed_loop import ClosedLoopConfig, fly
from spiking_attitude.control.flight_report import summarise


def test_table_rows_and_reuse(tmp_path):
    summary = summarise(fly(None, ClosedLoopConfig(estimator="fc", duration_s=0.5, switch_s=0.0)), "fc")
    text = fly_sweep.table([summary])
    assert text.count("\n") == 3 and "fc (baseline)" in text and "| yes |" in text
    assert len(fly_sweep.row(summary)) == len(fly_sweep.HEADER)
    unstable = {**summary, "stable": False, "divergence": {"reason": "tilt above the limit", "time_s": 4.2}}
    assert "no: tilt above the limit at 4.20 s" in fly_sweep.row(unstable)[4]
    path = fly_sweep.flight_dir(tmp_path, "arena", 200.0, 5.0, "network")
    assert path.name == "arena_200hz_5ms"
    path.mkdir()
    (path / "flight.json").write_text(json.dumps({**summary, "checkpoint": {"sha256": "abc"}}))
    assert fly_sweep.is_done(path, "abc", 0.5, 0)
    assert not fly_sweep.is_done(path, "new", 0.5, 0)  # a new checkpoint flies again
    assert not fly_sweep.is_done(path, "abc", 60.0, 0)
