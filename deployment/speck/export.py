"""``export_speck(model, out_dir)``: check, assign cores, quantize and write the chip configuration.

Writes into ``out_dir``:

- ``speck_config.json``: the documented configuration (``deployment.speck.config``);
- ``memory_report.txt``: the per-core memory table;
- with the real samna installed, the configuration is also built and validated by samna through
  sinabs (``samna_validated`` in the JSON says whether that happened).

Nothing is written when the network breaks a chip limit (:class:`SpeckIncompatible` lists every
violation) or when a layer's weights all round to zero (:class:`QuantizationError`): every check runs
before the first file is written, and each file is written atomically.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from torch import nn

from deployment.files import atomic_path, write_json
from deployment.speck.config import chip_config, samna_configuration
from deployment.speck.constraints import check
from deployment.speck.extract import extract
from deployment.speck.mapping import assign_cores, format_memory_report, memory_report
from deployment.speck.quantize import check_not_all_zero, quantize_graph
from deployment.speck.samna_support import samna_status
from deployment.speck.sinabs_bridge import SpeckIncompatible


@dataclass(frozen=True)
class SpeckExport:
    config_path: Path
    report_path: Path
    cores: list[int]
    memory_table: str
    samna_validated: bool
    bias_ticks: int = 1


def export_speck(
    model: nn.Module,
    out_dir: str | os.PathLike[str],
    provenance: dict | None = None,
    bias_ticks: int | str = 1,
) -> SpeckExport:
    """Check ``model`` against the chip, map and quantize it, write the configuration into ``out_dir``.

    ``bias_ticks``: ticks of the chip's leak clock per 5 ms frame (``deployment.speck.quantize``)."""
    graph = extract(model)
    violations = check(graph)
    if violations:
        raise SpeckIncompatible(violations)
    cores = assign_cores([layer.memory for layer in graph.layers])
    quantized = quantize_graph(graph, bias_ticks)
    check_not_all_zero(quantized)
    samna_validated = False
    if samna_status() == "real":
        samna_configuration(model, cores, bias_ticks=quantized.bias_ticks)  # raises if samna rejects it
        samna_validated = True
    extra = {
        "model": model.spec.to_dict() if hasattr(model, "spec") else None,
        "samna_validated": samna_validated,
        "provenance": provenance,
    }
    config = chip_config(graph, quantized, cores, model=model, extra=extra)
    table = format_memory_report(memory_report(graph, cores))
    out = Path(out_dir)
    config_path = write_json(out / "speck_config.json", config)
    report_path = out / "memory_report.txt"
    with atomic_path(report_path) as tmp:
        tmp.write_text(table + "\n", encoding="utf-8")
    return SpeckExport(config_path, report_path, cores, table, samna_validated, quantized.bias_ticks)
