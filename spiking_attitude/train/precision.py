"""Which mixed precision pays on this machine: ``run.amp: auto`` resolved from the hardware.

bfloat16 autocast trains about 3x more frames per CPU-second than float32 on a CPU with AMX or
AVX512-BF16 (measured: ``benchmarks/bench_training.py``, docs/training.md), and is several times
*slower* on one without: there oneDNN emulates bfloat16 through float32 conversions. On a GPU,
bfloat16 runs on every card since Ampere.

Design choices:
- Detected, never assumed: machines in one pool differ (the same 2-core slot was an Intel Xeon with
  AMX one day and an AMD EPYC with AVX2 only the next). The answer is recorded in the run's
  provenance (``precision``), so a figure can be traced to the arithmetic that made it.
- ``amp: true`` is obeyed even where it is slow (the user asked), with one warning; ``auto`` is the
  CPU recipe's setting.
"""

from __future__ import annotations

import functools
import warnings
from typing import Literal

import torch

AmpSetting = bool | Literal["auto"]


@functools.cache
def cpu_features() -> dict[str, bool]:
    """The CPU's bfloat16-relevant instruction sets, as torch's CPU dispatcher sees them."""
    cpu = torch.cpu
    return {
        "avx512_bf16": bool(getattr(cpu, "_is_avx512_bf16_supported", lambda: False)()),
        "amx": bool(getattr(cpu, "_is_amx_tile_supported", lambda: False)()),
        "avx512": bool(getattr(cpu, "_is_avx512_supported", lambda: False)()),
    }


def fast_bfloat16(device: torch.device) -> bool:
    """Whether bfloat16 matrix arithmetic is native (fast) on ``device``."""
    if device.type == "cuda":
        return bool(torch.cuda.is_bf16_supported())
    features = cpu_features()
    return features["avx512_bf16"] or features["amx"]


def resolve_amp(amp: AmpSetting, amp_dtype: str, device: torch.device) -> bool:
    """``run.amp`` as a yes or no for ``device``: ``auto`` means bfloat16 where it is native."""
    if amp == "auto":
        return amp_dtype == "bfloat16" and fast_bfloat16(device)
    if amp and amp_dtype == "bfloat16" and not fast_bfloat16(device):
        warnings.warn(
            f"run.amp is true but {device} has no native bfloat16 (AMX / AVX512-BF16): bfloat16 "
            "autocast is slower than float32 here; `run.amp: auto` chooses by the hardware",
            stacklevel=2,
        )
    return bool(amp)


def describe(amp: AmpSetting, amp_dtype: str, device: torch.device) -> dict[str, object]:
    """What a run record keeps about its arithmetic."""
    enabled = resolve_amp(amp, amp_dtype, device)
    record: dict[str, object] = {
        "amp_setting": amp,
        "autocast": amp_dtype if enabled else None,
        "device": str(device),
    }
    if device.type == "cpu":
        record["cpu_features"] = cpu_features()
    return record
