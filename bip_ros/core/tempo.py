"""The partner's own tempo from their reach, for the BIP filters (report claim 2); it builds on
the still-hand test and the rest regions of :mod:`bip_ros.core.stillness`:

* **tempo** (:class:`OnsetTempo`): from the onset on, the time the partner's hand takes to
  get as far from its start as the prior hand is where it moves fastest (mid-reach), against
  the phase the prior takes between the same two distances, is the partner's own phase
  velocity; where it lies above the filter's 95 % interval of its velocity it replaces the
  mean (:func:`tempo_step`), once per interaction. A filter that reaches the moving prior
  only after the partner is well on the way otherwise keeps a velocity near the prior's, plus
  whatever the catch-up gave (report claim 2: a fast partner's velocity followed their speed
  with a slope of 0.05 against the ideal 0.26).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .stillness import GRID, HeldSamples, RestRegions

__all__ = ['OnsetTempo', 'TempoLevels', 'tempo_levels', 'tempo_step', 'TEMPO_Z']


@dataclass(frozen=True)
class TempoLevels:
    """Where the prior's reach is measured for the onset tempo (:class:`OnsetTempo`): the
    prior mean hand's squared whitened distance from its phase-0 position reaches ``start2``
    (the still-hand threshold: the motion onset) at phase ``start_phase`` and ``mid2`` (its
    value where the prior hand moves fastest, the middle of the reach) at ``mid_phase``."""

    start2: float
    mid2: float
    start_phase: float
    mid_phase: float


def tempo_levels(rest: RestRegions) -> TempoLevels | None:
    """The :class:`TempoLevels` of ``rest``'s prior hand; None without rules, or where the
    prior hand never moves by the still-hand test before its fastest point."""
    if not rest.enabled or rest.hand is None or not np.all(rest.test.inv_var > 0):
        return None
    ph = np.linspace(0.0, 1.0, GRID)
    d = np.sqrt(((rest.hand - rest.hand[0]) ** 2 * rest.test.inv_var).sum(axis=1))
    start = math.sqrt(rest.test.threshold)
    n = GRID if not math.isfinite(rest.rest_phase) else int(round(rest.rest_phase * (GRID - 1))) + 1
    k_mid = int(np.argmax(np.diff(d[:max(n, 2)]))) + 1   # the reach's fastest step
    mid = float(d[k_mid])
    if mid <= start or not np.any(d[:k_mid + 1] >= start):
        return None

    def phase_at(level: float) -> float:                 # first crossing, interpolated
        k = int(np.flatnonzero(d >= level)[0])
        if k == 0:
            return 0.0
        return float(ph[k - 1] + (level - d[k - 1]) / (d[k] - d[k - 1]) * (ph[k] - ph[k - 1]))

    return TempoLevels(start * start, mid * mid, phase_at(start), phase_at(mid))


class OnsetTempo:
    """The partner's tempo from their own reach: the time their hand takes from the motion
    onset (its distance from the first still observation crossing the still-hand threshold)
    to the distance the prior hand has where it moves fastest, against the phase the prior
    takes between the same two distances (:class:`TempoLevels`). Distances from the start are
    compared, so the estimate needs no phase estimate. A partner who reaches less far than
    the prior takes longer to its mid-reach distance (under-estimated), one who reaches
    further less long (on the report's full protocol the estimate follows ``1 / duration``
    with a correlation of about 0.8 per speed and a 12-13 % relative error).

    Made at the onset (:meth:`start`, from the last held observation and the onset one); fed
    every observation after it (:meth:`observe`, one whitened distance each) until it returns
    the phase velocity, once.
    """

    def __init__(self, levels: TempoLevels, inv_var: np.ndarray, origin: np.ndarray,
                 t_start: float, t_prev: float, d2_prev: float) -> None:
        self.levels, self.inv_var, self.origin = levels, inv_var, origin
        self.t_start = t_start                 # when the hand crossed the onset distance
        self._prev = (t_prev, d2_prev)
        self.done = False                      # the mid-reach distance has been reached

    @classmethod
    def start(cls, levels: TempoLevels | None, inv_var: np.ndarray, held: HeldSamples,
              t: float, y: np.ndarray) -> 'OnsetTempo | None':
        """At the onset observation ``y`` (time ``t``), before ``held`` is replayed."""
        if levels is None or not held.values:
            return None
        origin = held.values[0]
        d_prev = math.sqrt(_d2(held.values[-1], origin, inv_var))
        d2 = _d2(y, origin, inv_var)
        d, t_prev, start = math.sqrt(d2), held.times[-1], math.sqrt(levels.start2)
        t_cross = t_prev + (start - d_prev) / (d - d_prev) * (t - t_prev) if d > d_prev else t
        return cls(levels, inv_var, origin, min(max(t_cross, t_prev), t), t, d2)

    def observe(self, t: float, y: np.ndarray) -> float | None:
        """The phase velocity when the hand reaches the prior's mid-reach distance (at time
        ``t`` with ``y``; :attr:`done` is then set), else None."""
        d2 = _d2(y, self.origin, self.inv_var)
        t_prev, d2_prev = self._prev
        self._prev = (t, d2)
        lv = self.levels
        if d2 < lv.mid2:
            return None
        self.done = True
        d, d_prev, mid = math.sqrt(d2), math.sqrt(d2_prev), math.sqrt(lv.mid2)
        t_mid = t_prev + (mid - d_prev) / (d - d_prev) * (t - t_prev) if d > d_prev else t
        if t_mid <= self.t_start:
            return None
        return (lv.mid_phase - lv.start_phase) / (t_mid - self.t_start)


TEMPO_Z = 1.959963984540054
"""The partner's own tempo replaces a filter's phase velocity only where it lies above the
filter's two-sided 95 % interval of it (:func:`tempo_step`)."""


def tempo_step(filt, mu: np.ndarray, y: np.ndarray) -> None:
    """One observation ``y`` for the tempo measurement of either filter (``filt._tempo``, an
    :class:`OnsetTempo`; ``mu`` its state mean, phase first). Once the hand is where the
    prior's moves fastest, the partner's tempo replaces the phase velocity mean when it lies
    above the filter's 95 % interval (:data:`TEMPO_Z` posterior standard deviations): until
    then the velocity has only followed a phase that the still prior hand before the reach
    could not place. Only upwards: a partner who reaches less far than the prior takes longer
    to its mid-reach distance, and a velocity set too low stalls the phase short of the end
    rest, where nothing restarts it."""
    v = filt._tempo.observe(filt.time, y)
    if filt._tempo.done:
        filt._tempo = None
    if v is not None and v - mu[1] > TEMPO_Z * filt.phase_velocity_std:
        mu[1] = v
        filt._clip()


def _d2(y: np.ndarray, origin: np.ndarray, inv_var: np.ndarray) -> float:
    d = y - origin
    return float(d @ (d * inv_var))
