"""The reachable set of the muscle pressures and the projection of a trajectory onto it.

A predicted trajectory (times ``t_k`` after its stamp, pressures ``p_k``) is *feasible* when
every sample lies inside the muscle's limits and every change, from the pressure the robot
is commanded at when the trajectory starts (``anchor``) and from point to point, is within
the reachable rate::

    lo <= p_k <= hi
    -fall * (t_k - t_{k-1}) <= p_k - p_{k-1} <= rise * (t_k - t_{k-1})     (t_{-1}, p_{-1}: anchor)

``rise`` / ``fall`` are the strictest rates downstream of ``/bip/trajectory``: the plant's
choked fill / exhaust rates (``config/plant.yaml``) and the smoother's rate limit
(``max_rate_fraction`` x the muscle's ``max_rate_pa_per_s``, ``config/smoother.yaml``).

:func:`project` is the forward rate-limited pass: each sample moves to the nearest value the
previous (already feasible) sample can reach. It is exactly what the smoother's limiter would
do to the trajectory if it followed it sample by sample, so a projected trajectory is one the
chain can follow and never clips. The uncertainty of the clipped part is reported by
:func:`clipped_std`: ``sqrt(std^2 + (raw - feasible)^2)`` per sample, the prediction's std
widened by how far the filter's mean had to be moved.

ROS-free, vectorised over muscles (loop over the trajectory's points only).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ['ReachableSet', 'project', 'outside_mask', 'clipped_std']

TOL_PA = 1.0         # slack of the feasibility check (Pa): rounding, float32 storage


@dataclass(frozen=True)
class ReachableSet:
    """Per-muscle limits (Pa) and reachable rates (Pa/s, > 0)."""

    lo: np.ndarray
    hi: np.ndarray
    rise: np.ndarray
    fall: np.ndarray

    def __post_init__(self) -> None:
        arrs = [np.asarray(getattr(self, k), float) for k in ('lo', 'hi', 'rise', 'fall')]
        n = max(a.size for a in arrs)
        arrs = [np.broadcast_to(a, (n,)).copy() if a.size in (1, n) else a for a in arrs]
        if any(a.shape != (n,) for a in arrs):
            raise ValueError('reachable set: lo, hi, rise, fall need one value per muscle')
        if not all(np.all(np.isfinite(a)) for a in arrs):
            raise ValueError('reachable set: non-finite value')
        if np.any(arrs[0] > arrs[1]):
            raise ValueError('reachable set: lo > hi')
        if np.any(arrs[2] <= 0) or np.any(arrs[3] <= 0):
            raise ValueError('reachable set: rates must be > 0')
        for k, a in zip(('lo', 'hi', 'rise', 'fall'), arrs):
            a.setflags(write=False)
            object.__setattr__(self, k, a)

    @property
    def n(self) -> int:
        return self.lo.size

    @classmethod
    def from_limits(cls, min_pa, max_pa, max_rate_pa_s, rate_fraction: float,
                    fill_rate_pa_s: float, exhaust_rate_pa_s: float) -> 'ReachableSet':
        """The set of a muscle set's limits, the smoother's rate limit (``rate_fraction`` x
        ``max_rate_pa_s``) and the plant's fill / exhaust rates: the strictest of each."""
        lim = np.asarray(max_rate_pa_s, float) * float(rate_fraction)
        return cls(np.asarray(min_pa, float), np.asarray(max_pa, float),
                   np.minimum(lim, float(fill_rate_pa_s)),
                   np.minimum(lim, float(exhaust_rate_pa_s)))

    @classmethod
    def load(cls, muscles, rate_fraction: float | None = None,
             plant_path=None) -> 'ReachableSet':
        """The shipped set: ``muscles`` (a ``MuscleSet``), the smoother's ``max_rate_fraction``
        (default: its configured value) and the plant's rates (``config/plant.yaml``)."""
        from bip_ros.params import load_node
        from bip_ros.params.plant import PlantParams
        plant = PlantParams.load(plant_path)
        if rate_fraction is None:
            rate_fraction = float(load_node('smoother')['max_rate_fraction'])
        return cls.from_limits(muscles.min_pa, muscles.max_pa, muscles.max_rate_pa_s,
                               rate_fraction, float(plant.max_fill_rate_pa_per_s),
                               float(plant.max_exhaust_rate_pa_per_s))


def _steps(times: np.ndarray, anchor_dt: float | None) -> np.ndarray:
    """Time available before each point: ``t_0 - t_anchor`` (inf without anchor), then the
    point spacing."""
    times = np.asarray(times, float)
    first = np.inf if anchor_dt is None else max(float(anchor_dt), 0.0)
    return np.concatenate([[first], np.diff(times)])


def project(times: np.ndarray, values: np.ndarray, reach: ReachableSet,
            anchor: np.ndarray | None = None, anchor_dt: float = 0.0) -> np.ndarray:
    """The feasible trajectory nearest ``values`` (N, n) Pa by the forward rate-limited pass.

    ``anchor`` (n,) Pa is the commanded pressure ``anchor_dt`` s before ``times[0]`` (None: the
    first point is only clipped to the limits). Non-finite values hold the previous sample.
    """
    v = np.asarray(values, float)
    if v.ndim != 2 or v.shape[1] != reach.n or v.shape[0] != np.asarray(times).shape[0]:
        raise ValueError(f'values must be (len(times), {reach.n}), got {v.shape}')
    dts = _steps(times, None if anchor is None else anchor_dt)
    out = np.empty_like(v)
    prev = None if anchor is None else np.clip(np.asarray(anchor, float), reach.lo, reach.hi)
    for k in range(v.shape[0]):
        x = v[k]
        if prev is not None:
            x = np.where(np.isfinite(x), x, prev)
            x = np.clip(x, prev - reach.fall * dts[k], prev + reach.rise * dts[k])
        else:
            x = np.where(np.isfinite(x), x, 0.5 * (reach.lo + reach.hi))
        prev = out[k] = np.clip(x, reach.lo, reach.hi)
    return out


def outside_mask(times: np.ndarray, values: np.ndarray, reach: ReachableSet,
                 anchor: np.ndarray | None = None, anchor_dt: float = 0.0,
                 tol_pa: float = TOL_PA) -> np.ndarray:
    """(N, n) True where a sample is outside the limits or not reachable from the previous
    sample (the first from ``anchor``, clamped to the limits, ``anchor_dt`` s before it)."""
    v = np.asarray(values, float)
    bad = ~np.isfinite(v) | (v < reach.lo - tol_pa) | (v > reach.hi + tol_pa)
    prev = np.vstack([np.full((1, reach.n), np.nan) if anchor is None
                      else np.clip(np.asarray(anchor, float), reach.lo, reach.hi)[None], v[:-1]])
    dts = _steps(times, None if anchor is None else anchor_dt)[:, None]
    with np.errstate(invalid='ignore'):
        d = v - prev
        up = d > reach.rise * dts + tol_pa
        down = d < -reach.fall * dts - tol_pa
    return bad | up | down


def clipped_std(raw: np.ndarray, feasible: np.ndarray, std: np.ndarray | None) -> np.ndarray:
    """Per-sample std (Pa) of a projected trajectory: the prediction's std (0 when unknown)
    combined with the part of the prediction that was clipped."""
    clip = np.asarray(raw, float) - np.asarray(feasible, float)
    s = np.zeros_like(clip) if std is None else np.asarray(std, float)
    return np.sqrt(s ** 2 + clip ** 2)
