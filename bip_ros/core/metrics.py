"""The paper's metrics: Time-to-Completion, phase error, trajectory RMSE, Pearson correlations."""
from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np


def sliding_variance(x: np.ndarray, window: int) -> np.ndarray:
    """Variance of each column of ``x (T, d)`` over windows ``[k, k + window)``; ``(T - window + 1, d)``."""
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    T = x.shape[0]
    if window < 1 or window > T:
        return np.zeros((0, x.shape[1]))
    c1 = np.concatenate([np.zeros((1, x.shape[1])), np.cumsum(x, axis=0)])
    c2 = np.concatenate([np.zeros((1, x.shape[1])), np.cumsum(x * x, axis=0)])
    s1 = c1[window:] - c1[:-window]
    s2 = c2[window:] - c2[:-window]
    mean = s1 / window
    return np.maximum(s2 / window - mean * mean, 0.0)


def time_to_completion(groups: Mapping[str, np.ndarray], thresholds: Mapping[str, float],
                       rate_hz: float, window_s: float = 2.0) -> float:
    """Time-to-Completion as a ratio of the trajectory length (paper §IV-B, Spatial Analysis).

    ``groups`` maps a group name (e.g. ``'human'``, ``'robot'``) to its samples ``(T, d)``,
    all on one time base at ``rate_hz``; ``thresholds`` gives each group's variance
    threshold, in that group's units squared (the paper: 0.001 for the human hand in m and
    for the robot in MPa). The TTC is the start of the first ``window_s`` window in which the
    variance of every DoF of every group is below its threshold, divided by the length. If no
    window qualifies the interaction never completed and 1.0 is returned.
    """
    lengths = {np.asarray(v).shape[0] for v in groups.values()}
    if len(lengths) != 1:
        raise ValueError(f'groups have different lengths: {sorted(lengths)}')
    T = lengths.pop()
    window = max(int(round(window_s * rate_hz)), 1)
    if T < window or T < 2:
        return 1.0
    ok = np.ones(T - window + 1, dtype=bool)
    for name, x in groups.items():
        if name not in thresholds:
            raise ValueError(f'no TTC threshold for group {name!r}')
        ok &= np.all(sliding_variance(x, window) < thresholds[name], axis=1)
    hits = np.flatnonzero(ok)
    if hits.size == 0:
        return 1.0
    return float(hits[0] / (T - 1)) if hits[0] > 0 else float(1.0 / (T - 1))


def phase_error(estimated: float, true: float) -> float:
    return abs(float(estimated) - float(true))


def checkpoint_counts(T: int, checkpoints: Sequence[float] = (0.25, 0.5, 0.75, 1.0)) -> list[int]:
    """Samples assimilated at each checkpoint: ``ceil(c T)`` (docs/INTERFACES.md)."""
    return [min(T, max(1, int(math.ceil(c * T - 1e-9)))) for c in checkpoints]


def rmse(pred: np.ndarray, true: np.ndarray) -> float:
    pred = np.asarray(pred, dtype=float)
    true = np.asarray(true, dtype=float)
    if pred.shape != true.shape:
        raise ValueError(f'prediction {pred.shape} and truth {true.shape} differ in shape')
    return float(np.sqrt(np.mean((pred - true) ** 2))) if pred.size else 0.0


def pearson_matrix(x: np.ndarray) -> np.ndarray:
    """Pearson correlation between the columns of ``x (T, d)``; constant columns give 0."""
    x = np.asarray(x, dtype=float)
    xc = x - x.mean(axis=0)
    norm = np.sqrt(np.sum(xc * xc, axis=0))
    safe = np.where(norm > 0, norm, 1.0)
    r = (xc.T @ xc) / np.outer(safe, safe)
    r[norm == 0, :] = 0.0
    r[:, norm == 0] = 0.0
    return np.clip(r, -1.0, 1.0)


def sliding_pearson(a: np.ndarray, b: np.ndarray, window: int) -> np.ndarray:
    """Pearson correlation of two signals over every window of ``window`` samples (NaN if flat)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError('sliding_pearson needs two 1-D signals of equal length')
    if window < 2 or window > a.size:
        return np.zeros(0)
    def wsum(x):
        c = np.concatenate([[0.0], np.cumsum(x)])
        return c[window:] - c[:-window]
    n = float(window)
    sa, sb = wsum(a), wsum(b)
    cov = wsum(a * b) - sa * sb / n
    va = wsum(a * a) - sa * sa / n
    vb = wsum(b * b) - sb * sb / n
    denom = np.sqrt(np.maximum(va, 0) * np.maximum(vb, 0))
    scale = max(np.max(np.abs(a)), np.max(np.abs(b)), 1e-300) ** 2 * n * 1e-12
    with np.errstate(invalid='ignore', divide='ignore'):
        r = np.where(denom > scale, cov / np.where(denom > 0, denom, 1.0), np.nan)
    return np.clip(r, -1.0, 1.0)
