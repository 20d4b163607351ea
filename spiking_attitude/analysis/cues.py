"""Linear probes of the cues in event frames: what a ridge regression on hand-made features can read.

A probe answers "is the signal there, and in what form?" before anyone blames the network or the
optimiser. Two feature families, both pooled over a coarse grid and normalised by the frame's event
count (so they do not just measure how busy the scene is):

- ``density_features``: the share of ON and OFF events per grid cell, plus the log event count. Where
  the scene shows horizon-like structure, tilt moves it, and these features should carry attitude.
- ``polarity_motion_features``: ``ON(x) OFF(x + d) - OFF(x) ON(x + d)`` along each image axis for small
  shifts ``d``. An edge's leading and trailing sides fire opposite polarities, and which side fires which
  depends on the motion's direction and on the edge's contrast. In a scene with a contrast prior (dark
  lines on bright mats) a single 5 ms frame thus shows the direction of the optic flow, hence the rates.
  The features change sign when ON and OFF are swapped, so the paper's polarity-flip augmentation (which
  swaps the channels and keeps the labels) removes exactly this cue: a network trained with it has to
  find the direction from the temporal order of events across frames instead.

Design choices: plain NumPy on ``(T, 2, H, W)`` count frames, pure functions, a closed-form ridge
solution with features standardised on the training set; the reference is the mean training label,
as in ``evaluate``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from spiking_attitude.errors import InputError


def _check_frames(frames: np.ndarray) -> np.ndarray:
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[1] != 2:
        raise InputError(None, "frames", "count frames of shape (T, 2, H, W)", f"shape {frames.shape}")
    return frames.astype(np.float64, copy=False)


def _pool(maps: np.ndarray, grid: tuple[int, int]) -> np.ndarray:
    """Mean of ``(T, H, W)`` maps over a ``rows x cols`` grid of cells -> ``(T, rows * cols)``."""
    rows, cols = grid
    t, h, w = maps.shape
    if rows > h or cols > w:
        raise InputError(None, "grid", f"at most {h} x {w} cells", f"{rows} x {cols}")
    r_edges = np.linspace(0, h, rows + 1).round().astype(int)
    c_edges = np.linspace(0, w, cols + 1).round().astype(int)
    out = np.empty((t, rows * cols))
    for i in range(rows):
        for j in range(cols):
            cell = maps[:, r_edges[i] : r_edges[i + 1], c_edges[j] : c_edges[j + 1]]
            out[:, i * cols + j] = cell.mean(axis=(1, 2))
    return out


def density_features(frames: np.ndarray, grid: tuple[int, int] = (6, 8)) -> np.ndarray:
    """Per frame: the share of all events in each (polarity, cell), then ``log1p`` of the count."""
    f = _check_frames(frames)
    total = f.sum(axis=(1, 2, 3))
    pooled = np.hstack([_pool(f[:, 0], grid), _pool(f[:, 1], grid)])
    share = pooled / (pooled.sum(axis=1, keepdims=True) + 1e-9)
    return np.hstack([share, np.log1p(total)[:, None]])


def polarity_motion_features(
    frames: np.ndarray, shifts: Sequence[int] = (1, 2, 3), grid: tuple[int, int] = (3, 4)
) -> np.ndarray:
    """Per frame, shift ``d`` and axis (rows: y, columns: x): ``ON(p) OFF(p + d) - OFF(p) ON(p + d)``
    pooled over ``grid``, divided by the frame's event count (+1). Odd under an ON/OFF swap."""
    f = _check_frames(frames)
    on, off = f[:, 0], f[:, 1]
    h, w = on.shape[1:]
    total = f.sum(axis=(1, 2, 3)) + 1.0
    parts = []
    for d in shifts:
        if not 0 < d < min(h, w):
            raise InputError(None, "shifts", f"integers in 1..{min(h, w) - 1}", repr(d))
        parts.append(_pool(on[:, :-d, :] * off[:, d:, :] - off[:, :-d, :] * on[:, d:, :], grid))
        parts.append(_pool(on[:, :, :-d] * off[:, :, d:] - off[:, :, :-d] * on[:, :, d:], grid))
    return np.hstack(parts) / total[:, None]


def causal_mean(features: np.ndarray, frames: int) -> np.ndarray:
    """Mean of each row with the ``frames - 1`` rows before it (fewer at the start): what a probe
    can know at a frame's end time without looking ahead."""
    if frames < 1:
        raise InputError(None, "frames", "a positive number of frames to average", repr(frames))
    x = np.asarray(features, dtype=np.float64)
    c = np.vstack([np.zeros((1, x.shape[1])), np.cumsum(x, axis=0)])
    k = np.arange(1, len(x) + 1)
    start = np.maximum(0, k - frames)
    return (c[k] - c[start]) / (k - start)[:, None]


@dataclass(frozen=True)
class ProbeResult:
    """Test RMSE per output of the probe and of the mean training label (same units as the labels)."""

    rmse: np.ndarray
    reference_rmse: np.ndarray
    correlation: np.ndarray

    @property
    def ratio(self) -> np.ndarray:
        return self.rmse / self.reference_rmse


def ridge_probe(
    train_x: np.ndarray, train_y: np.ndarray, test_x: np.ndarray, test_y: np.ndarray, penalty: float = 10.0
) -> ProbeResult:
    """Fit ``y = W [standardised x, 1]`` on the training rows by ridge regression, score the test rows."""
    if len(train_x) != len(train_y) or len(test_x) != len(test_y):
        raise InputError(None, "probe", "as many feature rows as label rows", "different counts")
    mu, sd = train_x.mean(axis=0), train_x.std(axis=0) + 1e-12
    a = np.hstack([(train_x - mu) / sd, np.ones((len(train_x), 1))])
    b = np.hstack([(test_x - mu) / sd, np.ones((len(test_x), 1))])
    reg = penalty * np.eye(a.shape[1])
    reg[-1, -1] = 0.0  # the intercept is not shrunk
    w = np.linalg.solve(a.T @ a + reg, a.T @ train_y)
    pred = b @ w
    rmse = np.sqrt(((pred - test_y) ** 2).mean(axis=0))
    reference = np.sqrt(((train_y.mean(axis=0) - test_y) ** 2).mean(axis=0))
    corr = np.array([np.corrcoef(pred[:, i], test_y[:, i])[0, 1] for i in range(test_y.shape[1])])
    return ProbeResult(rmse, reference, corr)
