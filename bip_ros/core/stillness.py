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
* **pause** (:class:`PauseWatch`): in the reach (past the onset, before ``rest_phase``), the
  partner's hand is still (within ``threshold`` of where it last moved) while the prior mean
  hand, from the phase the filter had then to the phase its predictions have carried it to
  since (the moves of its updates, corrections of where the partner is, not counted:
  :meth:`PauseWatch.updated`), has moved away from it by more than ``threshold``, the hand
  is not where the filter expects the reach to end (:func:`arrival_threshold`), and the
  prior's own observed hand does not turn (every observed DoF) between the phases the
  filter has had since, widened by its phase std
  (:func:`turning_points`, :meth:`PauseWatch.prior_still`: an observed DoF of a partially
  observed movement stands still at its turning points while the interaction goes on): the
  partner is not where the filter's pace puts them but where they were, so they have
  stopped. The filter
  then holds the phase and reports a phase velocity of 0 (an explicit stopped mode: the
  constant-velocity model would instead carry the phase on, the weights absorbing the
  mismatch, and the end-rest floor would mistake the pause for the arrival), skips the still
  observations, and when the hand moves again goes on from the held state, the end-rest
  deadline moved by the length of the pause. A partner slower than half the filter's pace
  is held the same way until the hand has moved (the still test then resets). A pause that
  lasts past that deadline (the time the demonstrations, at their mean pace from the onset,
  would have ended) is taken for an arrival, when the hand stopped, short of where the
  prior's reach ends: the phase goes to ``rest_phase`` and the end rest finishes at the mean
  pace from the stop (from the time-out if that is already over); no pause after that.
* **tempo** (:class:`OnsetTempo`): from the onset on, the time the partner's hand takes to
  get as far from its start as the prior hand is where it moves fastest (mid-reach), against
  the phase the prior takes between the same two distances, is the partner's own phase
  velocity; where it lies above the filter's 95 % interval of its velocity it replaces the
  mean (:func:`tempo_step`), once per interaction. A filter that reaches the moving prior
  only after the partner is well on the way otherwise keeps a velocity near the prior's, plus
  whatever the catch-up gave (report claim 2: a fast partner's velocity followed their speed
  with a slope of 0.05 against the ideal 0.26).

Pause or arrival? A hand that stops short of where the *prior* ends may have arrived: a
partner faster than the filter (the phase lags the stop) or one whose reach ends elsewhere
(demonstrators' final hands spread 7-8 cm per axis). A position test against the prior's end
spread cannot tell that from a pause mid-reach, but the filter's *posterior* can: having
followed this partner's reach, its belief of where this reach ends, ``h(1)`` under the
posterior weights, has covariance ``J P J'`` (``J`` the basis row at phase 1). The stop is
an arrival when the still hand is within that covariance plus the observation noise of the
predicted end (the whitened squared distance under the ``1 - ARRIVAL_LEVEL`` chi-square
quantile), a pause when that hypothesis is rejected. The level is large on purpose (0.05,
against the still test's 1e-3): a pause taken for an arrival makes the robot finish the
handshake while the partner waits, an arrival taken for a pause only makes it wait until the
deadline below, so the rule leans to pauses.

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
from typing import Callable

import numpy as np

from .model import BipModel

__all__ = ['RestRegions', 'StillnessTest', 'HeldSamples', 'PauseWatch', 'replay_onset', 'arrive',
           'OnsetTempo', 'TempoLevels', 'tempo_levels', 'tempo_step', 'TEMPO_Z',
           'stillness_threshold', 'arrival_threshold', 'ARRIVAL_LEVEL', 'turning_points',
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
puts the end of the reach for one who paused (module docstring)."""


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


def turning_points(hand: np.ndarray) -> np.ndarray:
    """Where each observed DoF of a tabulated prior hand (``(GRID, D_o)``) stands still:
    ``(GRID, D_o)``, True at the grid phases where the DoF's slope changes sign (or is 0).

    A DoF that turns stands still there while the interaction goes on: a partner at the
    turning point of a partially observed movement (the handwritten set observes x of a 2-D
    stroke, x turns where the stroke reverses in x and goes on in y) holds the observed hand
    still without having stopped (:class:`PauseWatch`). A straight reach has no turning
    point between its rests."""
    d = np.diff(np.asarray(hand, float), axis=0)
    sign = np.sign(d)
    turn = np.zeros(hand.shape, bool)
    turn[1:-1] = (sign[1:] != sign[:-1]) | (sign[1:] == 0)
    return turn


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


class PauseWatch:
    """The pause rule (module docstring): is the partner stopped in the reach?

    Fed every observation after the onset (:meth:`observe`); :attr:`paused` says whether the
    filter holds the phase now. Only the hand where it last moved and the filter's phase then
    are kept, so a step costs two table look-ups and two whitened distances (and, when the
    hand is still away from the filter's pace, the filter's ``end_score``: one ``D_o x D_o``
    solve).
    """

    def __init__(self, rest: RestRegions) -> None:
        self.rest = rest
        self.arrival = arrival_threshold(rest.test.inv_var.size)
        # the prior hand's turning points, cumulative per DoF (None: no table, no gate)
        self._turns = (None if rest.hand is None
                       else np.cumsum(turning_points(rest.hand), axis=0))
        self.paused = False
        self.timed_out = False                  # the last pause outlasted the deadline
        self.arrived = False                    # ... so the partner arrived: no more pauses
        self._ref: np.ndarray | None = None     # the hand where it last moved
        self._ref_phase = 0.0                   # the filter's phase then
        self._jump = 0.0                        # phase moved by the filter's updates since
        self._before: float | None = None       # the phase given to the last observe
        self.since = 0.0                        # filter time the last pause began

    def observe(self, t: float, y: np.ndarray, phase: float,
                end_score: Callable[[np.ndarray], float], deadline: float = math.inf,
                phase_std: float = 0.0) -> float:
        """One observation ``y`` at filter time ``t`` with the filter at ``phase`` (before its
        update); ``end_score(y)``: the squared distance of ``y`` from the filter's own
        predicted hand at phase 1, whitened by that prediction's posterior covariance plus
        the observation noise (a partner who stopped where the filter believes this reach
        ends has arrived, not paused, even if the prior's reach would go on; compared with
        :func:`arrival_threshold`, only when the hand is still away from the filter's pace).
        Returns the length (s) of a pause that this observation ends,
        else 0. A pause still going at ``deadline`` (filter time) ends with
        :attr:`timed_out` set (the filter then takes the partner to have arrived).
        ``phase_std``: the filter's phase standard deviation, the band of phases the still
        spell may have begun at (:meth:`prior_still`)."""
        rest = self.rest
        self.timed_out = False
        self._before = phase
        if self._ref is None or rest.test.moved(y, self._ref):
            ended = t - self.since if self.paused else 0.0
            self._ref, self._ref_phase, self.paused = np.array(y, dtype=float), phase, False
            self._jump = 0.0
            return ended
        if self.paused and t >= deadline:
            self.paused, self.timed_out, self.arrived = False, True, True
        elif not (self.paused or self.arrived) and rest.onset_phase <= phase < rest.rest_phase:
            # at the filter's pace: its prediction since, not its updates' corrections of
            # where the partner is (a lagging filter catching up is no still hand)
            paced = phase - self._jump
            ahead = self._ref + (rest.prior_hand(paced) - rest.prior_hand(self._ref_phase))
            if (rest.test.moved(y, ahead) and not self.prior_still(phase, phase_std)
                    and end_score(y) > self.arrival):
                self.paused, self.since = True, t
        return 0.0

    def updated(self, phase: float) -> None:
        """The filter's phase after its update with the observation just given to
        :meth:`observe` (the update's move of the phase is not the partner's pace)."""
        if self._before is not None:
            self._jump += phase - self._before
            self._before = None

    def prior_still(self, phase: float, phase_std: float) -> bool:
        """Does the prior itself hold the observed hand still where the partner may be? True
        when every observed DoF of the prior mean hand turns (:func:`turning_points`)
        between the phase at which the hand last moved and ``phase``, widened by ``BAND_Z``
        phase standard deviations each way and clipped to the reach ``[onset_phase,
        rest_phase]`` (beyond it the onset and end rules, and the end-score test, decide).
        Then the still hand is what a partner does who goes on, not a pause."""
        if self._turns is None:
            return False
        rest, n = self.rest, GRID - 1
        lo = max(min(self._ref_phase, phase) - BAND_Z * phase_std, rest.onset_phase)
        hi = min(max(self._ref_phase, phase) + BAND_Z * phase_std, rest.rest_phase, 1.0)
        if hi < lo:
            return False
        i, j = int(math.floor(lo * n)), int(math.ceil(hi * n))
        before = self._turns[i - 1] if i > 0 else 0
        return bool(np.all(self._turns[j] - before > 0))


BAND_Z = 1.959963984540054
"""Half-width, in phase standard deviations, of the band :meth:`PauseWatch.prior_still`
searches: the two-sided ``ARRIVAL_LEVEL`` normal quantile."""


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
    """A pause outlasted the deadline (:class:`PauseWatch`), in either filter (``mu``: its
    state mean, phase first): the partner arrived when the hand stopped; the end rest from
    ``rest_phase`` on, at the mean pace from the stop (from now if that would already be over)."""
    rest = filt._rest
    mu[0] = min(max(mu[0], rest.rest_phase), 1.0)
    filt._end_ref, filt._end_still = y.copy(), True
    v0 = filt.model.phase_velocity_mean
    t_end = rest.end_time(filt._pause.since, float(mu[0]), v0)
    filt._t_end = t_end if t_end > filt.time else rest.end_time(filt.time, float(mu[0]), v0)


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
