"""The temporal rules around a BIP filter's measurement update, one home for both filters
(:class:`bip_ros.core.filter.BipFilter`, :class:`bip_ros.core.ebip.EnsembleBipFilter`):

* the observation is checked (:func:`checked_observation`);
* while the filter waits for the hand to move (:mod:`bip_ros.core.stillness`), a still hand
  is only kept; the first move starts the interaction at the onset and starts measuring the
  partner's tempo (:mod:`bip_ros.core.tempo`);
* in the reach, the pause rule (:class:`bip_ros.core.pause.PauseWatch`) holds the phase of a
  partner who stopped (no update), or, for a pause that outlasted the deadline, takes the
  partner to have arrived (:func:`bip_ros.core.stillness.arrive`; the update then learns only
  the weights);
* in the end rest, whether the hand is still where it last moved (the end-rest velocity
  floor of the filters' ``_clip``);
* then the filter's own update, the tempo step and the pause rule's record of how far the
  update moved the phase.

:func:`update_with_rules` reads and sets the attributes both filters share (``waiting``,
``_held``, ``_tempo``, ``_pause``, ``_rest``, ``_t_end``, ``_end_ref``, ``_end_still``,
``time``) and calls their ``_start_at_onset``, ``_end_score`` and ``_update``;
:class:`TemporalFilter`, the base class of both, gives them ``update`` and the phase, phase
velocity and pause flag the rules report.
"""
from __future__ import annotations

import math

import numpy as np

from .stillness import arrive
from .tempo import OnsetTempo, tempo_step

__all__ = ['checked_observation', 'update_with_rules', 'TemporalFilter']


def checked_observation(y_obs, n: int) -> np.ndarray:
    """``y_obs`` as a 1-D float64 array of ``n`` finite values (data units); ValueError
    otherwise. A 1-D float64 array is used as it is (the hot path: no copy)."""
    y = y_obs
    if type(y) is not np.ndarray or y.ndim != 1 or y.dtype != np.float64:
        y = np.asarray(y_obs, dtype=float).reshape(-1)
    if y.shape[0] != n:
        raise ValueError(f'expected {n} observed values, got {y.shape[0]}')
    total = float(y.sum())                      # NaN/inf propagate into the sum
    if not math.isfinite(total) and not np.isfinite(y).all():
        raise ValueError('observation contains NaN or inf')
    return y


def update_with_rules(filt, mu: np.ndarray, y: np.ndarray) -> None:
    """One checked observation ``y`` through the rules (module docstring) and ``filt``'s
    update; ``mu``: the filter's mean vector, phase and phase velocity first."""
    arrived = False
    if filt.waiting:
        if not filt._held.moved(filt.time, y):
            return                       # kept for the onset (stillness.HeldSamples)
        filt._tempo = OnsetTempo.start(filt._tempo_levels, filt._rest.test.inv_var,
                                       filt._held, filt.time, y)
        filt._start_at_onset()
    elif filt._pause is not None:
        filt._t_end += filt._pause.observe(filt.time, y, float(mu[0]), filt._end_score,
                                           filt._t_end, filt.phase_std)
        if filt._pause.timed_out:        # at rest_phase: this hand must not pull it back
            arrive(filt, mu, y)
            arrived = True
        elif filt._pause.paused:
            return                       # stopped in the reach: nothing to learn
    if mu[0] >= filt._rest.rest_phase:
        filt._end_still = filt._rest.still_since(y, filt._end_ref)
        filt._end_ref = y.copy() if not filt._end_still else filt._end_ref
    filt._update(y, arrived)
    if filt._tempo is not None:
        tempo_step(filt, mu, y)          # the partner's own tempo (tempo.OnsetTempo)
    if filt._pause is not None:
        filt._pause.updated(filt.phase)


class TemporalFilter:
    """The base class of both BIP filters: :meth:`update` through the rules, and the phase,
    phase velocity and pause flag they report. A filter supplies ``_head()`` (its mean
    vector, phase and phase velocity first), ``_z_off`` (one entry per observed DoF) and what
    :func:`update_with_rules` uses."""

    def _head(self) -> np.ndarray:
        raise NotImplementedError

    @property
    def phase(self) -> float:
        return float(self._head()[0])

    @property
    def phase_velocity(self) -> float:
        """The phase velocity estimate; 0 while the filter waits for the hand to move
        or holds a pause (:class:`bip_ros.core.pause.PauseWatch`)."""
        return 0.0 if self.waiting or self.paused else float(self._head()[1])

    @property
    def paused(self) -> bool:
        """Is the partner stopped in the reach (phase held)?"""
        return self._pause is not None and self._pause.paused

    def update(self, y_obs: np.ndarray) -> None:
        """Measurement update with the observed DoFs (data units, model's observed order),
        inside the temporal rules (:func:`update_with_rules`)."""
        update_with_rules(self, self._head(), checked_observation(y_obs, self._z_off.shape[0]))
