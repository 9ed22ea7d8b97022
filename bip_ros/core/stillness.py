"""Where the demonstrations' observed hand rests, and a test of whether the partner's hand has
moved: the two temporal rules of the BIP filters (issue 11, item 2).

Where the observed DoFs do not change with the phase (the still hand before the reach and
after it), an observation says nothing about *when* the partner is; the constant-velocity
phase model (paper Eq. 3) then carries the phase on at whatever velocity it has. That makes a
partner who waits look like one who is on the way (the phase runs into the reach, and the
robot with it), and a partner who slowed or paused in the reach look like one who stopped for
ever (a phase velocity driven to ~0 in the reach stays there in the rest that follows, where
nothing observed could restart it). The rules below replace the model where it has no data:

* **onset** (:attr:`RestRegions.onset_phase`): while the partner's hand is within
  ``threshold`` of its first observation (the still-hand test, :meth:`StillnessTest.moved`)
  the filter holds the phase, reports a phase velocity of 0 and keeps the observations
  (:class:`HeldSamples`). When the hand has moved, the temporal state restarts where the
  prior mean hand has moved by the same test: ``onset_phase``, at the demonstrations' mean
  phase velocity with the prior's phase variances, after conditioning the weights on the
  kept observations mapped evenly onto the rest before it. The demonstrations are thereby
  aligned at motion onset by the same rule as the run-time detection, and a partner who
  waited any length of time re-finds the phase;
* **end rest** (:attr:`RestRegions.rest_phase`): from the phase at which the prior mean hand
  is within ``threshold`` of its final position on, and while the partner's hand is still
  (within ``threshold`` of where it last moved, :meth:`RestRegions.still_since`), the
  partner has arrived and nothing observed tells the phase any more. The rest of the
  interaction (the robot completing the handshake) then runs fast enough to end when the
  demonstrations, at their mean phase velocity, would have ended counted from the onset
  (:meth:`RestRegions.end_time`, :meth:`RestRegions.end_velocity`): a partner who was slow or
  paused in the reach does not leave the phase stuck where the reach ended. A faster
  estimate (a fast partner) is kept;
* **pause** and **tempo**: the mid-reach pause rule (:class:`bip_ros.core.pause.PauseWatch`)
  and the partner's own tempo from the onset (:class:`bip_ros.core.tempo.OnsetTempo`)
  build on the still-hand test here; their own modules describe them.

The threshold is the ``1 - false_alarm`` quantile of the chi-square distribution with
``D_o`` degrees of freedom, on the difference of two observations whitened by twice a still
hand's scatter (:func:`observation_scatter`, the demonstrations' basis-fit residual): the hand
has moved when "it is where it was, up to its own scatter" is rejected. ``false_alarm`` is
bip_node's
``stillness_false_alarm`` (0 switches both rules off: the paper's constant-velocity model).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .model import BipModel

__all__ = ['RestRegions', 'StillnessTest', 'HeldSamples', 'replay_onset', 'arrive',
           'stillness_threshold', 'arrival_threshold', 'ARRIVAL_LEVEL',
           'observation_scatter', 'final_spread',
           'prior_observed_mean', 'rest_regions', 'GRID', 'HOLD_CAPACITY']

GRID = 401
"""Evenly spaced phases on which the prior hand is tabulated to find its rest regions."""


def stillness_threshold(false_alarm: float, n_observed: int) -> float:
    """Squared whitened distance above which a still hand counts as moved (chi-square
    ``1 - false_alarm`` quantile, ``n_observed`` degrees of freedom); inf for 0."""
    if not (math.isfinite(false_alarm) and 0.0 <= false_alarm < 1.0):
        raise ValueError(f'false_alarm must lie in [0, 1), got {false_alarm}')
    if false_alarm == 0.0:
        return math.inf
    from scipy.stats import chi2
    return float(chi2.isf(false_alarm, int(n_observed)))


ARRIVAL_LEVEL = 0.05
"""Probability that the pause rule takes a partner who arrived where the filter's posterior
puts the end of the reach for one who paused (:mod:`bip_ros.core.pause`, "Pause or arrival?")."""


def arrival_threshold(n_observed: int, level: float = ARRIVAL_LEVEL) -> float:
    """Squared whitened distance from the filter's predicted end hand (posterior plus
    observation noise) below which a stopped hand counts as arrived (chi-square ``1 - level``
    quantile, ``n_observed`` degrees of freedom)."""
    from scipy.stats import chi2
    return float(chi2.isf(level, int(n_observed)))


def prior_observed_mean(model: BipModel, phases: np.ndarray) -> np.ndarray:
    """The prior mean of the observed DoFs at ``phases``, data units ``(N, D_o)``."""
    sl = model.weight_slices()
    obs = model.observed_idx
    out = np.stack([model.bases[d].values(phases) @ model.mean_w[sl[d]] for d in obs], axis=1)
    return model.from_scaled(out, obs)


def observation_scatter(model: BipModel) -> np.ndarray:
    """Variance of a still hand's observations per observed DoF, data units: the basis-fit
    residual of the demonstrations (tracking noise and what the bases cannot follow).

    The filter's own observation noise is this residual times a factor (chosen by
    cross-validation, ``bip_ros.core.tuning``, or ``TrainingConfig.noise_inflation``) that
    also covers how far a demonstration strays from the prior; the still-hand test compares a
    partner with themselves, so that factor is divided out again.
    """
    obs = model.observed_idx
    var = model.noise_var[obs].astype(float).copy()
    chosen = (model.noise_tuning or {}).get('chosen') or {}
    groups = (model.noise_tuning or {}).get('groups') or {}
    scales = chosen.get('scales') or {}
    if scales and groups:
        by_name = {name: float(scales[g]) for g, names in groups.items() if g in scales
                   for name in names}
        var /= np.array([by_name.get(model.dof_names[d], 1.0) for d in obs])
    else:
        inflation = (model.training or {}).get('noise_inflation')
        if inflation:
            var /= float(inflation)
    return var * model.scale[obs] ** 2


def final_spread(model: BipModel) -> np.ndarray:
    """The filter's observation noise variance per observed DoF, data units: prior hand
    positions closer than this to the prior's final one are, to the filter's observation
    model, the end of the reach."""
    obs = model.observed_idx
    return model.noise_var[obs] * model.scale[obs] ** 2


@dataclass(frozen=True)
class StillnessTest:
    """Has the hand moved from a reference position? ``inv_var`` is ``1 / (2 R)`` per observed
    DoF (data units), ``threshold`` the squared distance of :func:`stillness_threshold`."""

    inv_var: np.ndarray
    threshold: float

    def distance2(self, y: np.ndarray, reference: np.ndarray) -> float:
        d = np.asarray(y, float) - reference
        return float(d @ (d * self.inv_var))

    def moved(self, y: np.ndarray, reference: np.ndarray) -> bool:
        return self.distance2(y, reference) > self.threshold


@dataclass(frozen=True)
class RestRegions:
    """The prior's still-hand regions: ``[0, onset_phase)`` and ``[rest_phase, 1]`` (none:
    ``onset_phase`` 0, ``rest_phase`` inf)."""

    test: StillnessTest
    onset_phase: float
    rest_phase: float
    hand: np.ndarray | None = None      # prior mean hand on GRID phases (GRID, D_o), data units
    end_inv_var: np.ndarray | None = None   # 1 / final_spread per observed DoF

    def prior_hand(self, phase: float) -> np.ndarray:
        """The prior mean hand at ``phase`` (nearest tabulated phase)."""
        i = int(round(min(max(phase, 0.0), 1.0) * (GRID - 1)))
        return self.hand[i]

    def at_end(self, y: np.ndarray, end: np.ndarray | None = None) -> bool:
        """Is ``y`` within the filter's observation noise of the final hand ``end`` (default
        the prior's; the criterion of ``rest_phase``)?"""
        d = np.asarray(y, float) - (self.hand[-1] if end is None else end)
        return float(d @ (d * self.end_inv_var)) <= self.test.threshold

    @property
    def enabled(self) -> bool:
        return math.isfinite(self.test.threshold)

    def still_since(self, y: np.ndarray, reference: np.ndarray | None) -> bool:
        """In the end rest: is the partner's hand ``y`` still where it was at ``reference``
        (the observation at which it last counted as moving; None: none yet)?"""
        return reference is not None and not self.test.moved(y, reference)

    @staticmethod
    def end_time(t_start: float, phase_start: float, mean_velocity: float) -> float:
        """When the demonstrations, at their mean phase velocity, would reach phase 1 from
        ``phase_start`` at ``t_start`` (the filter's clock, s)."""
        return t_start + max(1.0 - phase_start, 0.0) / mean_velocity

    @staticmethod
    def end_velocity(phase: float, t: float, t_end: float) -> float:
        """The least phase velocity in the end rest: what reaches phase 1 at ``t_end``
        (:meth:`end_time` of the onset); 0 once ``t_end`` has passed (no rule then: a partner
        slower than that is followed as the constant-velocity model does)."""
        remaining = t_end - t
        return (1.0 - phase) / remaining if remaining > 0.0 else 0.0


def rest_regions(model: BipModel, false_alarm: float,
                 noise_var_data: np.ndarray | None = None) -> RestRegions:
    """The rest regions of ``model``'s prior hand under the still-hand test.

    ``noise_var_data``: a still hand's observation variance per observed DoF in data units
    (default :func:`observation_scatter`).
    ``onset_phase`` is the first tabulated phase at which the prior mean hand has moved from
    its phase-0 value (the still-hand test), ``rest_phase`` the first after the last one at
    which it is still away from its phase-1 value, judged against :func:`final_spread` (the
    same chi-square quantile: where the prior hand is within the filter's own observation
    noise of its end, the observation model cannot tell the phase from the end). With the
    rules off (``false_alarm`` 0) there is no rule (``onset_phase`` 0, ``rest_phase`` inf); a
    prior hand that never leaves its start has ``onset_phase`` 0, one that never comes to
    rest ``rest_phase`` inf.
    """
    var = np.asarray(observation_scatter(model) if noise_var_data is None else noise_var_data,
                     float)
    test = StillnessTest(1.0 / (2.0 * var), stillness_threshold(false_alarm, var.size))
    if not math.isfinite(test.threshold):
        return RestRegions(test, 0.0, math.inf)
    ph = np.linspace(0.0, 1.0, GRID)
    h = prior_observed_mean(model, ph)
    d_start = ((h - h[0]) ** 2 * test.inv_var).sum(axis=1)
    d_end = ((h - h[-1]) ** 2 / final_spread(model)).sum(axis=1)
    away = np.flatnonzero(d_start > test.threshold)
    onset = float(ph[away[0]]) if away.size else 0.0
    not_there = np.flatnonzero(d_end > test.threshold)
    # a prior hand that never leaves its start, or never arrives: no rule of that kind
    rest = float(ph[min(not_there[-1] + 1, GRID - 1)]) if not_there.size else math.inf
    return RestRegions(test, onset, max(rest, onset), h, 1.0 / final_spread(model))


HOLD_CAPACITY = 256
"""Most still-hand observations kept while waiting (every other one is dropped when full, the
first kept, so they still cover the wait evenly): a bound on memory and on the replay at the
onset (256 updates, ~10 ms at the paper's size, once per interaction)."""


class HeldSamples:
    """The observations of a still hand while a filter waits for the motion onset.

    At the onset the filter replays them (:meth:`replay`): those older than the prior's rest
    before the onset lasts at the demonstrations' mean pace (``(onset phase - initial phase)
    / mean velocity`` s before the onset) are conditioned on at the initial phase (the partner
    waited longer than the demonstrators; all are within the still-hand test of the first),
    the others run through the filter's own predict / update in real time from the initial
    phase. After such a long wait the phase is at least the onset phase and the velocity at
    least the prior's: a still hand says nothing about the partner's pace. A partner who
    moved sooner (like the handwritten set's, who start at once) is filtered exactly as
    without the rule.
    """

    def __init__(self, test: StillnessTest, capacity: int = HOLD_CAPACITY) -> None:
        self.test, self.capacity = test, int(capacity)
        self.times: list[float] = []
        self.values: list[np.ndarray] = []

    def moved(self, t: float, y: np.ndarray) -> bool:
        """Whether ``y`` (at filter time ``t``) has left the first observation; if not it is
        kept."""
        if self.values and self.test.moved(y, self.values[0]):
            return True
        if len(self.values) >= self.capacity:
            self.times, self.values = self.times[::2], self.values[::2]
        self.times.append(float(t))
        self.values.append(np.array(y, dtype=float))
        return False

    def waited_long(self, t_onset: float, phase_start: float, onset_phase: float,
                    mean_velocity: float) -> bool:
        """Did the wait last at least the prior's rest before the onset?"""
        t0 = self.times[0] if self.times else t_onset
        return (t_onset - t0) * mean_velocity >= max(onset_phase - phase_start, 0.0)

    def replay(self, t_onset: float, phase_start: float, onset_phase: float,
               mean_velocity: float):
        """``(dt, y, at_start)`` steps: ``at_start`` observations are conditioned on at the
        initial phase (no time passes); the others follow ``dt`` s of prediction; a last
        ``(dt, None, False)`` reaches the onset observation's time."""
        t_rest = t_onset - max(onset_phase - phase_start, 0.0) / mean_velocity
        prev = max(t_rest, self.times[0]) if self.times else t_onset
        for t, y in zip(self.times, self.values):
            if t < t_rest:
                yield 0.0, y, True
            else:
                yield t - prev, y, False
                prev = t
        yield t_onset - prev, None, False


def replay_onset(filt, rest: RestRegions, mean_velocity: float) -> tuple[bool, float]:
    """The onset replay of both filters (:meth:`HeldSamples.replay`): ``filt`` (a
    ``BipFilter`` or ``EnsembleBipFilter``) stops waiting, and its held observations run
    through its own ``predict`` / ``_update`` (the wait beyond the prior's rest conditioned at
    the initial phase); its clock is back at the onset observation's time after. Returns
    whether the wait lasted the prior's rest (:meth:`HeldSamples.waited_long`) and the onset
    phase, for the filter's own "at least the prior" step."""
    held, now = filt._held, filt.time
    filt.waiting, filt._held = False, None
    start = filt.phase
    onset = max(start, rest.onset_phase)
    long_wait = held.waited_long(now, start, onset, mean_velocity)
    for dt, y, at_start in held.replay(now, start, onset, mean_velocity):
        filt.predict(dt)
        if y is not None:
            filt._update(y, at_start)
    filt.time = now
    return long_wait, onset


def arrive(filt, mu: np.ndarray, y: np.ndarray) -> None:
    """A pause outlasted the deadline (:class:`bip_ros.core.pause.PauseWatch`), in either
    filter (``mu``: its state mean, phase first): the partner arrived when the hand stopped;
    the end rest from ``rest_phase`` on, at the mean pace from the stop (from now if that would
    already be over)."""
    rest = filt._rest
    mu[0] = min(max(mu[0], rest.rest_phase), 1.0)
    filt._end_ref, filt._end_still = y.copy(), True
    v0 = filt.model.phase_velocity_mean
    t_end = rest.end_time(filt._pause.since, float(mu[0]), v0)
    filt._t_end = t_end if t_end > filt.time else rest.end_time(filt.time, float(mu[0]), v0)
