"""Alpha-beta filter that smooths the jumps between successive predicted trajectories (§III-C)."""
from __future__ import annotations

import math

import numpy as np


class AlphaBetaSmoother:
    """Vectorised alpha-beta tracker: ``x`` follows a target signal with a velocity state.

    Each step predicts ``x + v dt``, then corrects by ``alpha`` of the residual and the
    velocity by ``beta * residual / dt``. Stable for ``0 < alpha <= 1`` and
    ``0 < beta < 4 - 2 alpha``; small values smooth more and lag more.
    """

    def __init__(self, alpha: float = 0.5, beta: float = 0.1) -> None:
        if not (0.0 < alpha <= 1.0):
            raise ValueError(f'alpha must lie in (0, 1], got {alpha}')
        if not (0.0 <= beta < 4.0 - 2.0 * alpha):
            raise ValueError(f'beta must lie in [0, 4 - 2 alpha) for stability, got {beta}')
        self.alpha = float(alpha)
        self.beta = float(beta)
        self.x: np.ndarray | None = None
        self.v: np.ndarray | None = None

    def reset(self, x0: np.ndarray, v0: np.ndarray | None = None) -> None:
        self.x = np.array(x0, dtype=float)
        self.v = np.zeros_like(self.x) if v0 is None else np.array(v0, dtype=float)

    def step(self, target: np.ndarray, dt: float, nominal_dt: float | None = None) -> np.ndarray:
        """Advance by ``dt`` seconds towards ``target``; returns a copy of the new value.

        ``nominal_dt``: the period the gains are tuned for. A shorter step (an extra tick) uses
        gains scaled to its length, ``1 - (1 - alpha)^(dt / nominal_dt)`` and
        ``beta * dt / nominal_dt``, so the velocity correction stays ``beta / nominal_dt`` x the
        residual and an early tick neither kicks the velocity nor overshoots."""
        target = np.asarray(target, dtype=float)
        if self.x is None:
            self.reset(target)
            return self.x.copy()
        if target.shape != self.x.shape:
            raise ValueError(f'target has shape {target.shape}, smoother holds {self.x.shape}')
        if not (math.isfinite(dt) and dt > 0):
            return self.x.copy()
        alpha, beta = self.alpha, self.beta
        if nominal_dt is not None and 0.0 < dt < nominal_dt:
            r = dt / nominal_dt
            alpha, beta = 1.0 - (1.0 - alpha) ** r, beta * r
        pred = self.x + self.v * dt
        resid = target - pred
        self.x = pred + alpha * resid
        self.v = self.v + (beta / dt) * resid
        return self.x.copy()
