"""Per-pixel sub-steps on a dyadic time grid (the shared grid; the refinement itself is
:func:`spiking_attitude.sim.render.substep_kernel`).

Design choice: the pixels that need sub-steps in a render step (rows ``r``) each get ``k[r]`` equal
sub-intervals, ``k`` a power of two up to ``kmax``, and their samples live on one shared grid of
``kmax + 1`` times: row ``r`` uses grid points ``0, s, 2s, ..., kmax`` with ``s = kmax / k[r]``. Refining a
row from ``k`` to ``2k`` renders only the new points, and the event kernel walks a row's samples
with the same stride, so nothing is ever repacked.
"""

from __future__ import annotations

import numpy as np


def next_pow2(x: np.ndarray) -> np.ndarray:
    """Smallest powers of two >= x (at least 1)."""
    return np.left_shift(1, np.ceil(np.log2(np.maximum(x, 1.0))).astype(np.int64))
