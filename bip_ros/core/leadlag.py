"""Lag compensation: the robot's dead time + first-order lag per muscle, and a lead by it.

The pressure chain from a published prediction to the measured pressure (10 Hz reference
sample-and-hold, driver PID, valve dead time, muscle lag) is modelled per muscle as a first
order plus dead time (FOPDT): ``y' = (u(t - d) - y) / tau``. For the ramps of a handshake its
delay is ``d + tau``. The compensation is a feed-forward in the smoother: it samples each
muscle's trajectory ``d + tau`` s ahead (:func:`sample_led`), so the robot is told now where
the prediction says it must be ``d + tau`` s from now, and ``/bip/trajectory`` stays the
prediction of the pressure. Measured with ``bench/lag.py`` (closed loop, new partners
fast / normal / slow): leading the published roll-out instead leaves the lag between the
published trajectory and the measured pressure where it was (104 / 90 / 95 ms against 105 /
90 / 95 ms) and raises the RMSE (1.97 / 1.72 / 1.46 kPa against 1.86 / 1.67 / 1.44 kPa); the
feed-forward halves the lag. A model inverse ``u = p(t + d) + tau p'(t + d)`` is the same
shift here: the identified ``tau`` is 0-10 ms (plant model) or 10-30 ms (demonstrations).

:func:`identify` fits ``d`` and ``tau`` per muscle from the demonstrations' reference
(linearly interpolated: the hold's half period is part of the chain) against the measured
pressure, by grid search on the simulated FOPDT response. The result, a :class:`LagModel`, is
stored in the model file (``BipModel.lag``; ``bip-ros identify-lag``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

__all__ = ['LagModel', 'lead', 'identify', 'fopdt_response', 'sample_trajectory', 'sample_led']


@dataclass(frozen=True)
class LagModel:
    """Per-muscle dead time ``d`` (s) and lag time constant ``tau`` (s)."""

    dead_time_s: np.ndarray
    tau_s: np.ndarray
    source: str = ''

    def __post_init__(self) -> None:
        d = np.asarray(self.dead_time_s, float).reshape(-1)
        t = np.asarray(self.tau_s, float).reshape(-1)
        if d.shape != t.shape or d.size == 0:
            raise ValueError('lag model: dead_time_s and tau_s need one value per muscle')
        if not (np.all(np.isfinite(d)) and np.all(np.isfinite(t))) or np.any(d < 0) \
                or np.any(t < 0) or np.any(d + t > 2.0):
            raise ValueError('lag model: times must be finite, >= 0 and d + tau <= 2 s')
        object.__setattr__(self, 'dead_time_s', d)
        object.__setattr__(self, 'tau_s', t)

    @property
    def n(self) -> int:
        return self.dead_time_s.size

    @property
    def lead_s(self) -> np.ndarray:
        """The delay of the chain for a ramp, per muscle (s): what the roll-out is led by."""
        return self.dead_time_s + self.tau_s

    def to_dict(self) -> dict:
        return {'dead_time_s': self.dead_time_s.tolist(), 'tau_s': self.tau_s.tolist(),
                'source': self.source}

    @classmethod
    def from_dict(cls, d: dict) -> 'LagModel':
        return cls(np.asarray(d['dead_time_s'], float), np.asarray(d['tau_s'], float),
                   str(d.get('source', '')))


def lead(times: np.ndarray, values: np.ndarray, lead_s: np.ndarray) -> np.ndarray:
    """``values`` (N, n) on ``times`` (N,), each column evaluated ``lead_s[j]`` s later (linear
    interpolation; the last point is held: the roll-out ends at phase 1)."""
    times = np.asarray(times, float)
    v = np.asarray(values, float)
    if times.size < 2:
        return v.copy()
    out = np.empty_like(v)
    for j in range(v.shape[1]):
        out[:, j] = np.interp(times + float(lead_s[j]), times, v[:, j])
    return out


def sample_trajectory(times: np.ndarray, values: np.ndarray, tau: float) -> np.ndarray:
    """A trajectory (N,) s / (N, n) at ``tau`` s after its stamp: linear in between, the ends
    held (what the smoother does)."""
    times = np.asarray(times, float)
    if times.shape[0] == 1 or tau <= times[0]:
        return np.asarray(values[0], float).copy()
    if tau >= times[-1]:
        return np.asarray(values[-1], float).copy()
    k = int(np.searchsorted(times, tau, side='right'))
    w = (tau - times[k - 1]) / (times[k] - times[k - 1])
    return (1.0 - w) * values[k - 1] + w * values[k]


def sample_led(times: np.ndarray, values: np.ndarray, tau: float,
               lead_s: np.ndarray) -> np.ndarray:
    """Muscle ``j`` of the trajectory at ``tau + lead_s[j]`` (the smoother's feed-forward)."""
    times = np.asarray(times, float)
    v = np.asarray(values, float)
    return np.array([np.interp(tau + float(lead_s[j]), times, v[:, j])
                     for j in range(v.shape[1])])


def fopdt_response(u: np.ndarray, dt: float, dead_s: float, tau_s: float) -> np.ndarray:
    """Response (K, m) of ``y' = (u(t - d) - y) / tau`` to ``u`` (K, m) on a ``dt`` grid,
    starting settled at ``u[0]``."""
    k = int(round(dead_s / dt))
    ud = np.vstack([np.repeat(u[:1], k, axis=0), u[:u.shape[0] - k]]) if k else u
    if tau_s <= 0:
        return ud.copy()
    a = float(np.exp(-dt / tau_s))
    zi = (a * ud[0])[None, :]
    y, _ = lfilter([1.0 - a], [1.0, -a], ud, axis=0, zi=zi)
    return y


def identify(pairs, n: int, dt: float = 0.01, min_span_pa: float = 20e3,
             dead_grid=None, tau_grid=None, source: str = 'demonstrations') -> LagModel:
    """FOPDT per muscle from ``pairs`` of ``(ref_t, ref (M, n), state_t, state (K, n))``.

    Muscles that move less than ``min_span_pa`` in every pair get the median of the others.
    """
    dead_grid = np.arange(0.0, 0.205, 0.01) if dead_grid is None else np.asarray(dead_grid)
    tau_grid = np.arange(0.0, 0.305, 0.01) if tau_grid is None else np.asarray(tau_grid)
    sse = np.zeros((dead_grid.size, tau_grid.size, n))
    moved = np.zeros(n, bool)
    for ref_t, ref, st_t, st in pairs:
        t0, t1 = max(ref_t[0], st_t[0]), min(ref_t[-1], st_t[-1])
        grid = np.arange(t0, t1, dt)
        u = np.column_stack([np.interp(grid, ref_t, ref[:, j]) for j in range(n)])
        y = np.column_stack([np.interp(grid, st_t, st[:, j]) for j in range(n)])
        mv = np.ptp(u, axis=0) > min_span_pa
        moved |= mv
        for a, d in enumerate(dead_grid):
            for b, tau in enumerate(tau_grid):
                e = fopdt_response(u, dt, d, tau) - y
                sse[a, b] += np.where(mv, np.sum(e ** 2, axis=0), 0.0)
    dead = np.zeros(n)
    tau = np.zeros(n)
    for j in np.flatnonzero(moved):
        a, b = np.unravel_index(int(np.argmin(sse[:, :, j])), sse.shape[:2])
        dead[j], tau[j] = dead_grid[a], tau_grid[b]
    if moved.any() and not moved.all():
        dead[~moved] = np.median(dead[moved])
        tau[~moved] = np.median(tau[moved])
    return LagModel(dead, tau, source)
