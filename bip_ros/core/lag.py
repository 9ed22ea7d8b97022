"""Control lag of a run: how late the measured pressure follows the published prediction.

The *prediction* at time ``t`` is the value the latest published trajectory (stamp <= t)
predicts for ``t`` (linear interpolation in its ``time_from_start``, ends held): what the
robot was told to be at. The *measured* pressure is ``/pam/state``. Per muscle that moves
(measured excursion above ``min_span_pa``) the lag is the shift ``L`` that maximises the
Pearson correlation of ``prediction(t - L)`` with ``measured(t)`` over the moving period
(where the measured pressure is between 5 % and 95 % of its excursion, padded by
``pad_s``), on a uniform grid, refined by a parabola through the peak. Positive: the robot
is late.

Also here: the RMSE of measured against predicted over the interaction and the share of
published samples outside the reachable set (:mod:`bip_ros.core.feasible`).

ROS-free; used by ``bench/lag.py``, the closed-loop simulator's report section
(``bip_ros.experiment.lag``) and the graph analysis.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .feasible import ReachableSet, outside_mask

__all__ = ['Trajectory', 'predicted_at', 'moving_window', 'xcorr_lag', 'LagStats',
           'lag_stats', 'outside_share']


@dataclass(frozen=True)
class Trajectory:
    """One published trajectory: its stamp (s), ``times`` (N,) s after it, ``values`` (N, n) Pa."""

    stamp: float
    times: np.ndarray
    values: np.ndarray


def predicted_at(trajs: list[Trajectory], t: np.ndarray, n: int) -> np.ndarray:
    """(len(t), n) prediction of the latest trajectory stamped at or before each ``t``; NaN
    before the first one."""
    t = np.asarray(t, float)
    out = np.full((t.size, n), np.nan)
    if not trajs:
        return out
    stamps = np.array([tr.stamp for tr in trajs])
    idx = np.searchsorted(stamps, t, side='right') - 1
    for k in np.unique(idx[idx >= 0]):
        sel = idx == k
        tr = trajs[k]
        tau = t[sel] - tr.stamp
        for j in range(n):
            out[sel, j] = np.interp(tau, tr.times, tr.values[:, j])
    return out


def moving_window(t: np.ndarray, x: np.ndarray, pad_s: float = 0.5,
                  lo_frac: float = 0.05, hi_frac: float = 0.95) -> tuple[float, float]:
    """The span of ``t`` where ``x`` (one muscle, measured) travels from ``lo_frac`` to
    ``hi_frac`` of its excursion from the first to the farthest value, padded by ``pad_s``."""
    x = np.asarray(x, float)
    dev = np.abs(x - x[0])
    span = dev.max()
    if not span > 0:
        return float(t[0]), float(t[-1])
    k0 = int(np.argmax(dev >= lo_frac * span))
    k1 = int(np.argmax(dev >= hi_frac * span))
    return float(t[k0]) - pad_s, float(t[max(k1, k0)]) + pad_s


def xcorr_lag(t: np.ndarray, pred: np.ndarray, meas: np.ndarray, window: tuple[float, float],
              max_lag_s: float = 1.0, step_s: float = 0.01) -> tuple[float, float]:
    """``(lag_s, correlation)`` of ``meas`` behind ``pred`` (both (K,) on times ``t``) over
    ``window``: the argmax over lags in ``[-max_lag_s, max_lag_s]`` of the Pearson correlation
    of ``pred(t - L)`` and ``meas(t)``; NaN when the window holds no variation."""
    t = np.asarray(t, float)
    ok = np.isfinite(pred) & np.isfinite(meas)
    t, pred, meas = t[ok], np.asarray(pred, float)[ok], np.asarray(meas, float)[ok]
    a, b = max(window[0], t[0] if t.size else 0.0), min(window[1], t[-1] if t.size else 0.0)
    if t.size < 3 or b - a < 4 * step_s:
        return float('nan'), float('nan')
    grid = np.arange(a, b, step_s)
    m = np.interp(grid, t, meas)
    m = m - m.mean()
    lags = np.arange(-max_lag_s, max_lag_s + 0.5 * step_s, step_s)
    corr = np.full(lags.size, np.nan)
    mn = np.linalg.norm(m)
    if not mn > 0:
        return float('nan'), float('nan')
    for i, lag in enumerate(lags):
        p = np.interp(grid - lag, t, pred)
        p = p - p.mean()
        pn = np.linalg.norm(p)
        if pn > 0:
            corr[i] = float(p @ m) / (pn * mn)
    if not np.any(np.isfinite(corr)):
        return float('nan'), float('nan')
    i = int(np.nanargmax(corr))
    lag = float(lags[i])
    if 0 < i < lags.size - 1 and np.all(np.isfinite(corr[i - 1:i + 2])):
        c0, c1, c2 = corr[i - 1:i + 2]
        den = c0 - 2 * c1 + c2
        if den < 0:
            lag += 0.5 * step_s * (c0 - c2) / den
    return lag, float(corr[i])


@dataclass
class LagStats:
    """Lag, RMSE and reachability of one interaction."""

    lag_s: np.ndarray                 # (n,) per muscle, NaN where the muscle does not move
    corr: np.ndarray                  # (n,) peak correlation
    moving: np.ndarray                # (n,) bool
    rmse_pa: float                    # measured vs predicted, all muscles, over the interaction
    rmse_true_pa: float = float('nan')  # the same against the true (noise-free) pressure
    n_outside: int = 0                # published samples outside the reachable set
    n_samples: int = 0                # published samples (points x muscles)
    extra: dict = field(default_factory=dict)

    @property
    def moving_lag_s(self) -> float:
        """Median lag over the moving muscles (s)."""
        v = self.lag_s[self.moving & np.isfinite(self.lag_s)]
        return float(np.median(v)) if v.size else float('nan')

    @property
    def outside_share(self) -> float:
        return self.n_outside / self.n_samples if self.n_samples else 0.0


def outside_share(trajs: list[Trajectory], reach: ReachableSet,
                  start: np.ndarray | None = None) -> tuple[int, int]:
    """``(outside, total)`` published samples outside ``reach``. Each trajectory's first point
    is checked from where the previous published trajectory puts the robot at its stamp
    (the commanded pressure the new one takes over from; ``start``, the rest pressures, for
    the first; None: not checked)."""
    bad = total = 0
    prev: Trajectory | None = None
    for tr in trajs:
        if prev is None:
            anc, dt = start, float(tr.times[0])
        else:
            anc = np.array([np.interp(tr.stamp - prev.stamp, prev.times, prev.values[:, j])
                            for j in range(prev.values.shape[1])])
            dt = float(tr.times[0])
        mask = outside_mask(tr.times, tr.values, reach, anc, dt)
        bad += int(mask.sum())
        total += mask.size
        prev = tr
    return bad, total


def lag_stats(trajs: list[Trajectory], state_t: np.ndarray, state: np.ndarray,
              span: tuple[float, float], min_span_pa: float = 20e3, max_lag_s: float = 1.0,
              reach: ReachableSet | None = None,
              start: np.ndarray | None = None, truth: np.ndarray | None = None) -> LagStats:
    """Lag per moving muscle, RMSE over ``span`` (the interaction, s) and, with ``reach``, the
    published samples outside it; with ``truth`` (the noise-free pressure at ``state_t``, a
    simulator's) also the RMSE against it."""
    state_t = np.asarray(state_t, float)
    state = np.asarray(state, float)
    n = state.shape[1]
    sel = (state_t >= span[0]) & (state_t <= span[1])
    t, meas = state_t[sel], state[sel]
    pred = predicted_at(trajs, t, n)
    good = np.all(np.isfinite(pred), axis=1)
    err = meas[good] - pred[good]
    rmse = float(np.sqrt(np.mean(err ** 2))) if err.size else float('nan')
    lag = np.full(n, np.nan)
    corr = np.full(n, np.nan)
    moving = np.zeros(n, bool)
    if good.sum() > 3:
        tg, mg, pg = t[good], meas[good], pred[good]
        moving = np.ptp(mg, axis=0) > min_span_pa
        for j in np.flatnonzero(moving):
            win = moving_window(tg, mg[:, j])
            lag[j], corr[j] = xcorr_lag(tg, pg[:, j], mg[:, j], win, max_lag_s)
    out = LagStats(lag, corr, moving, rmse)
    if truth is not None:
        e = np.asarray(truth, float)[sel][good] - pred[good]
        out.rmse_true_pa = float(np.sqrt(np.mean(e ** 2))) if e.size else float('nan')
    if reach is not None:
        out.n_outside, out.n_samples = outside_share(trajs, reach, start)
    return out
