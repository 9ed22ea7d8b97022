"""The mid-reach pause rule of the BIP filters (issue 11, item 2): is the partner stopped in
the reach? It builds on the still-hand test and the rest regions of
:mod:`bip_ros.core.stillness` (``threshold`` below is that test's):

* **pause** (:class:`PauseWatch`): in the reach (past the onset, before ``rest_phase`` by more
  than ``BAND_Z`` of the filter's phase stds), the partner's hand is still (within
  ``threshold`` of where it last moved) while the prior mean hand, from the phase the
  filter had then to the phase its predictions have carried it to since (the moves of its
  updates, corrections of where the partner is, not counted:
  :meth:`PauseWatch.updated`), has moved away from it by more than ``threshold``, the hand
  is not where the filter expects the reach to end
  (:func:`bip_ros.core.stillness.arrival_threshold`), and the prior's own observed hand does
  not turn (every observed DoF) between the phases the filter has had since, widened by its
  phase std
  (:func:`turning_points`, :meth:`PauseWatch.prior_still`: an observed DoF of a partially
  observed movement stands still at its turning points while the interaction goes on), and
  the hand's last move went at the filter's pace (:meth:`PauseWatch.at_pace`, below): the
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

A stop or a slowing? A partner who stops in the reach stops from the pace the filter has
followed them at; a partner who arrives decelerates into the end of the reach (a bell-shaped
speed profile), and a slow one creeps the last centimetres at less than the still test's
threshold per few samples, while the filter, which expects the prior's mid-reach speed at
its phase, calls every such spell a pause. The hand's last move (from where it had moved
before to where it last moved: a step of at least the still threshold, over the time the
hand took for it) is compared with the prior mean hand's move between the filter's phases at
those two observations, with the still test itself (the same whitened distance and
threshold: the difference of two independent noisy observations against the difference of
two prior positions). Equal within the test, the hand was moving at the filter's pace until
it stood still: a stop, a pause. Different, the hand was already off the filter's pace,
slowing into its arrival or slower than the filter: no pause (the filter's updates and the
end rule follow it). A hand whose last move was within the test of the pace and which then
stands still is held as before; no new level is involved.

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

On by default (``FilterConfig.pause_hold`` / ``EnsembleConfig.pause_hold``; off by asking).
With the pace test, and no pause where the filter's phase band (``BAND_Z`` phase stds) reaches
``rest_phase`` (there the end rule decides), the report's full protocol (partners who never
pause) starts 15 pauses in 12 of its 48 moving interactions (42 in 17 without the pace
test), all short (the hand moves on), and no interaction is left held: every one ends at a
phase of 0.993 or more (2 slow ones stayed held at 0.28-0.29 before). ``bench/temporal.py``:
mid-reach pauses of 1-4 s give a lowest phase velocity of 0.00 (EKF) / 0.08 (eBIP) of the
prior and an end-phase error of 0.002 (0.25 / 0.33 and up to 0.013 with the rule off); the
speed cells are those of the rule off within 0.4 % of RMSE. Claim 2 of the report
(``bench/velocity_spread.py --full``) holds: velocity std fast 0.0535 / normal 0.0192 /
slow 0.0147 (0.0140 with the rule off).
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from .stillness import GRID, RestRegions, arrival_threshold

__all__ = ['PauseWatch', 'turning_points', 'BAND_Z']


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


class PauseWatch:
    """The pause rule (module docstring): is the partner stopped in the reach?

    Fed every observation after the onset (:meth:`observe`); :attr:`paused` says whether the
    filter holds the phase now. Only the hand where it last moved and the filter's phase then
    are kept (with, from the first still step after a move, the hand less the prior's there
    and :meth:`at_pace` of that move), so a still step costs one table look-up and two
    whitened distances (and, when the hand is still away from the filter's pace, the
    turning-point gate and the filter's ``end_score``: one ``D_o x D_o`` solve).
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
        self._step: tuple[np.ndarray, float] | None = None  # the hand's last move, its phases
        # of the last move, fixed until the next, computed at the first still step after it:
        self._ref_off: np.ndarray | None = None  # _ref less the prior hand at _ref_phase
        self._paced: bool | None = None         # at_pace()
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
            y = np.array(y, dtype=float)
            if self._ref is not None:
                self._step = (y - self._ref, self._ref_phase)
            self._ref, self._ref_phase, self.paused = y, phase, False
            self._ref_off = self._paced = None
            self._jump = 0.0
            return ended
        if self.paused and t >= deadline:
            self.paused, self.timed_out, self.arrived = False, True, True
        elif (not (self.paused or self.arrived)
              and rest.onset_phase <= phase < rest.rest_phase - BAND_Z * phase_std):
            # at the filter's pace: its prediction since, not its updates' corrections of
            # where the partner is (a lagging filter catching up is no still hand)
            if self._ref_off is None:
                self._ref_off = self._ref - rest.prior_hand(self._ref_phase)
            ahead = self._ref_off + rest.prior_hand(phase - self._jump)
            if (rest.test.moved(y, ahead) and self._at_pace_since_move()
                    and not self.prior_still(phase, phase_std)
                    and end_score(y) > self.arrival):
                self.paused, self.since = True, t
        return 0.0

    def at_pace(self) -> bool:
        """Did the hand's last move go at the filter's pace? True when the step from where
        the hand had moved before to where it last moved is within the still test of the
        prior mean hand's step between the filter's phases at those two observations (module
        docstring: a stop from the pace is a pause, a hand already slowing is not), or when
        no step is known yet (the rule leans to pauses)."""
        if self._step is None:
            return True
        step, phase0 = self._step
        rest = self.rest
        prior = rest.prior_hand(self._ref_phase) - rest.prior_hand(phase0)
        return not rest.test.moved(step, prior)

    def _at_pace_since_move(self) -> bool:
        """:meth:`at_pace`, computed once per move of the hand."""
        if self._paced is None:
            self._paced = self.at_pace()
        return self._paced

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
searches, and of the margin below ``rest_phase`` a pause must start in: the two-sided
``ARRIVAL_LEVEL`` normal quantile."""
