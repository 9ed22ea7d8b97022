"""One test interaction of the experiment and the arrays the analysis reads from it."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ['Interaction', 'state_on_hand', 'fill_nan', 'recording_array']


@dataclass
class Interaction:
    """One test interaction with what the analysis needs."""

    kind: str                    # 'bip', 'static', 'pause'
    row: str                     # table row: 'BIP (fast)', 'Static (1)', ...
    speed: str
    participant: str
    trained: bool
    rec: object
    ttc: float = float('nan')
    history: object | None = None
    onset: float | None = None
    end: float | None = None
    goal: np.ndarray | None = None


def state_on_hand(rec) -> np.ndarray:
    """Measured pressures (Pa) interpolated onto the hand's time base, ``(T, n_muscles)``."""
    t, st = rec.state_t, rec.state
    idx = np.searchsorted(t, rec.hand_t, side='right') - 1
    idx = np.clip(idx, 0, t.size - 2)
    w = np.clip((rec.hand_t - t[idx]) / (t[idx + 1] - t[idx]), 0.0, 1.0)[:, None]
    return st[idx] * (1 - w) + st[idx + 1] * w


def fill_nan(x: np.ndarray) -> np.ndarray:
    """A copy of ``x`` with each column's NaN rows linearly interpolated (ends held)."""
    x = np.array(x, float)
    for j in range(x.shape[1]):
        bad = ~np.isfinite(x[:, j])
        if bad.any() and (~bad).any():
            x[bad, j] = np.interp(np.flatnonzero(bad), np.flatnonzero(~bad), x[~bad, j])
    return x


def recording_array(rec) -> np.ndarray:
    """``(T, 3 + n_muscles)``: hand x, y, z (m) then measured pressures (Pa) at 30 Hz."""
    return np.hstack([fill_nan(rec.hand), state_on_hand(rec)])
