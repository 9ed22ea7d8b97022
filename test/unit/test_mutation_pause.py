"""The mid-reach pause rule (``bip_ros.core.stillness.PauseWatch``, ``turning_points``):
behaviours that mutation testing found unpinned. Each case is on a hand-made prior hand whose
values are known exactly (a straight 1-D reach ``10 * phase``: the prior hand moves 0.025 per
grid step, 1.0 per 0.1 of phase), so the expected verdicts and lengths are derived by hand;
the turning-point gate is checked against a slow loop over the grid written from the
docstrings.
"""
import math

import numpy as np
import pytest
from scipy.stats import chi2, norm

from bip_ros.core import pause as pz
from bip_ros.core.pause import PauseWatch, turning_points
from bip_ros.core.stillness import GRID, RestRegions, StillnessTest

N = GRID - 1


def _line(onset=0.0, rest=0.8, dims=1, hand=None):
    """A prior hand ``10 * phase`` per DoF (or ``hand``), threshold 1 on the squared distance
    with inv_var 1: a still hand has moved when it is more than 1 away."""
    if hand is None:
        hand = np.repeat((np.arange(GRID) / 40.0)[:, None], dims, axis=1)   # exact k / 40
    d = hand.shape[1]
    return RestRegions(StillnessTest(np.ones(d), 1.0), onset, rest, hand, np.ones(d))


def far(_y):
    """``end_score`` of a filter that expects the reach to end far away: never arrived."""
    return 1e9


Y = np.array([2.0])


# ------------------------------------------------------------------------ turning points
def ref_turning_points(hand):
    """Slow reference: at interior grid phase k a DoF stands still when its slope into k and
    its slope out of k differ in sign, or the slope out of k is 0."""
    n, d = hand.shape
    out = np.zeros((n, d), bool)
    for k in range(1, n - 1):
        for j in range(d):
            into = np.sign(hand[k, j] - hand[k - 1, j])
            out_of = np.sign(hand[k + 1, j] - hand[k, j])
            out[k, j] = bool(into != out_of or out_of == 0)
    return out


def test_turning_points_by_hand():
    hand = np.array([[0, 5], [1, 5], [1, 4], [2, 3], [1, 3], [0, 3], [0, 4]])
    got = turning_points(hand)
    assert got.dtype == bool and got.shape == (7, 2)
    # DoF 0 slopes + 0 + - - 0: turns at 1 (flat out), 2 (0 -> +), 3 (+ -> -), 5 (flat out)
    # DoF 1 slopes 0 - - 0 0 +: turns at 1 (0 -> -), 3 (flat), 4 (flat), 5 (0 -> +)
    np.testing.assert_array_equal(got, [[0, 0], [1, 1], [1, 0], [1, 1], [0, 1], [1, 1], [0, 0]])


def test_turning_points_of_an_unsigned_integer_table_are_those_of_its_values():
    # a hand tabulated in unsigned integer units (pixels): a fall is a fall, not a wrap-around
    hand = np.array([[3], [5], [4], [4], [2], [6]], dtype=np.uint16)
    np.testing.assert_array_equal(turning_points(hand)[:, 0], [0, 1, 1, 1, 1, 0])
    np.testing.assert_array_equal(turning_points(hand), turning_points(hand.astype(float)))


def test_turning_points_match_the_slow_reference():
    rng = np.random.default_rng(3)
    hand = rng.integers(0, 3, size=(40, 3)).astype(float)       # many ties and reversals
    np.testing.assert_array_equal(turning_points(hand), ref_turning_points(hand))
    smooth = np.stack([np.sin(np.linspace(0, 7, GRID)), np.linspace(0, 1, GRID)], axis=1)
    got = turning_points(smooth)
    np.testing.assert_array_equal(got, ref_turning_points(smooth))
    assert got[:, 1].sum() == 0 and got[:, 0].sum() == 2       # sin turns at pi/2, 3 pi/2


# ------------------------------------------------------------------------ the watch state
def test_a_new_watch_is_not_paused_and_waits_for_its_first_hand():
    w = PauseWatch(_line())
    assert w.paused is False and w.timed_out is False and w.arrived is False
    w.updated(0.7)                        # no observation yet: nothing to correct
    assert w.observe(0.0, Y, 0.2, far) == 0.0 and w.paused is False and w.timed_out is False
    # the first observation is the reference: from 0.2 on at the filter's pace
    assert w.observe(0.1, Y, 0.25, far) == 0.0 and not w.paused   # prior moved 0.5
    assert w.observe(0.2, Y, 0.31, far) == 0.0 and w.paused       # 1.1
    assert w.since == 0.2


def test_the_arrival_bound_is_the_chi_square_quantile_of_the_observed_dofs():
    assert PauseWatch(_line()).arrival == pytest.approx(chi2.ppf(0.95, 1), rel=1e-12)
    assert PauseWatch(_line(dims=3)).arrival == pytest.approx(chi2.ppf(0.95, 3), rel=1e-12)
    assert pz.BAND_Z == pytest.approx(norm.ppf(1 - 0.05 / 2), rel=1e-12)


def test_the_hand_must_be_more_than_the_threshold_from_the_paced_prior():
    w = PauseWatch(_line())
    w.observe(0.0, Y, 0.2, far)
    assert w.observe(0.1, Y, 0.3, far) == 0.0 and not w.paused        # exactly 1 away: still
    w = PauseWatch(_line())
    w.observe(0.0, Y, 0.2, far)
    assert w.observe(0.1, Y, 0.3025, far) == 0.0 and w.paused         # 1.025 away
    # the paced prior is ahead of the hand where it last moved, not of the prior hand: a hand
    # at 3.0 with the filter from 0.2 to 0.3 is where the pace puts it
    w = PauseWatch(_line())
    w.observe(0.0, Y, 0.2, far)
    w.observe(0.1, np.array([2.9]), 0.3, far)                           # moved? 0.81: no
    assert not w.paused


def test_a_pause_lasts_until_the_hand_moves_from_where_it_stopped():
    w = PauseWatch(_line())
    w.observe(0.0, Y, 0.2, far)
    w.observe(0.5, Y, 0.4, far)
    assert w.paused and w.since == 0.5
    # still (within 1 of 2.0) while the filter's phase is held or runs on: the pause goes
    # on from 0.5, however far the prior gets
    for t, y, phase in [(0.6, 2.9, 0.4), (0.7, 1.1, 0.5), (1.0, 2.0, 0.7)]:
        assert w.observe(t, np.array([y]), phase, far) == 0.0 and w.paused and w.since == 0.5
    assert w.observe(1.25, np.array([3.5]), 0.4, far) == 0.75 and w.paused is False
    # the new reference is (3.5, phase 0.4): a still hand there is paced from 0.4
    assert w.observe(1.3, np.array([3.5]), 0.45, far) == 0.0 and not w.paused
    assert w.observe(1.4, np.array([3.5]), 0.51, far) == 0.0 and w.paused and w.since == 1.4


def test_the_reach_runs_from_the_onset_phase_to_short_of_the_rest_phase():
    for phase, paused in [(0.4, True), (0.8, False), (0.7975, True)]:
        w = PauseWatch(_line(onset=0.4))
        w.observe(0.0, Y, phase - 0.15, far)
        w.observe(0.1, Y, phase, far)
        assert w.paused is paused, phase


def test_the_filters_end_hand_is_an_arrival_only_within_its_bound():
    w = PauseWatch(_line())
    w.observe(0.0, Y, 0.2, far)
    w.observe(0.1, Y, 0.4, lambda y: w.arrival)          # exactly at the bound: arrived
    assert not w.paused
    w.observe(0.2, Y, 0.4, lambda y: w.arrival * (1 + 1e-9))
    assert w.paused
    seen = []
    w = PauseWatch(_line())
    w.observe(0.0, Y, 0.2, lambda y: seen.append(y.copy()) or 1e9)
    w.observe(0.1, np.array([2.25]), 0.4, lambda y: seen.append(y.copy()) or 1e9)
    assert len(seen) == 1 and seen[0][0] == 2.25         # scored: the still hand now


def test_the_updates_moves_of_the_phase_add_up_and_count_once():
    w = PauseWatch(_line())
    w.observe(0.0, Y, 0.2, far)
    for k in range(1, 4):                 # three updates each move the phase 0.1 on
        w.updated(0.2 + 0.1 * k)
        w.updated(0.9)                    # a second call without an observe: no move
        # paced phase 0.2 each time: the hand is where the filter's pace puts it
        assert w.observe(0.1 * k, Y, 0.2 + 0.1 * k, far) == 0.0 and not w.paused
    w.updated(0.5)                        # this update did not move it: jump stays 0.3
    assert w.observe(0.4, Y, 0.55, far) == 0.0 and not w.paused   # paced 0.25: 0.5 away
    assert w.observe(0.5, Y, 0.61, far) == 0.0 and w.paused       # paced 0.31: 1.1 away


def test_the_paced_phase_is_the_phase_less_the_updates_moves():
    w = PauseWatch(_line())
    w.observe(0.0, Y, 0.2, far)
    w.updated(0.3)                         # +0.1
    w.observe(0.1, Y, 0.3, far)
    w.updated(0.25)                        # -0.05: jump 0.05
    # the paced phase at 0.34 is 0.29: 0.9 from 0.2, still
    assert w.observe(0.2, Y, 0.34, far) == 0.0 and not w.paused
    w.updated(0.34)
    # at 0.36: paced 0.31, 1.1 from 0.2
    assert w.observe(0.3, Y, 0.36, far) == 0.0 and w.paused
    # the hand moves, at the filter's pace (1.6 from 0.2 to 0.36): the updates' moves
    # are forgotten
    w.observe(0.4, np.array([3.6]), 0.36, far)
    w.updated(0.46)
    assert w.observe(0.5, np.array([3.6]), 0.46, far) == 0.0 and not w.paused
    w.updated(0.46)
    assert w.observe(0.6, np.array([3.6]), 0.5, far) == 0.0 and not w.paused   # paced 0.4
    w.updated(0.5)
    assert w.observe(0.7, np.array([3.6]), 0.58, far) == 0.0 and w.paused      # paced 0.48


def test_without_a_deadline_a_pause_never_times_out():
    w = PauseWatch(_line())
    w.observe(0.0, Y, 0.2, far)
    w.observe(0.1, Y, 0.4, far)
    assert w.observe(1e6, Y, 0.4, far) == 0.0 and w.paused and not w.timed_out
    # with one: at it, and only while paused
    assert w.observe(2e6, Y, 0.4, far, deadline=2e6) == 0.0
    assert w.timed_out is True and w.paused is False and w.arrived is True
    w = PauseWatch(_line())
    w.observe(0.0, Y, 0.2, far, deadline=1.0)
    w.observe(5.0, Y, 0.25, far, deadline=1.0)         # not paused: no time-out
    assert not w.timed_out and not w.arrived and not w.paused
    w.observe(5.1, Y, 0.4, far, deadline=1.0)          # a pause starts after the deadline
    assert w.paused and not w.timed_out
    w.observe(5.2, Y, 0.4, far, deadline=1.0)
    assert w.timed_out and w.arrived
    assert w.observe(5.3, np.array([9.0]), 0.4, far) == 0.0     # moved, no pause was on
    assert not w.timed_out and w.arrived


def test_a_pause_that_times_out_does_not_report_a_length():
    w = PauseWatch(_line())
    w.observe(0.0, Y, 0.2, far)
    w.observe(0.5, Y, 0.4, far)
    assert w.observe(3.0, Y, 0.4, far, deadline=3.0) == 0.0 and w.timed_out
    assert w.observe(3.5, np.array([8.0]), 0.4, far, deadline=3.0) == 0.0


# ------------------------------------------------------------------ the turning-point gate
def ref_prior_still(rest, ref_phase, phase, phase_std):
    """Slow reference of the docstring: the band of phases from where the hand last moved
    to ``phase``, widened by BAND_Z stds, clipped to [onset, rest] and to 1, rounded outward
    to the grid; every DoF must turn on a grid phase of it."""
    lo = max(min(ref_phase, phase) - pz.BAND_Z * phase_std, rest.onset_phase)
    hi = min(max(ref_phase, phase) + pz.BAND_Z * phase_std, rest.rest_phase, 1.0)
    if hi < lo:
        return False
    turns = ref_turning_points(rest.hand)
    ks = [k for k in range(GRID) if math.floor(lo * N) <= k <= math.ceil(hi * N)]
    return all(any(turns[k, j] for k in ks) for j in range(turns.shape[1]))


def _zigzag():
    """Two DoFs: DoF 0 turns at grid phases 100, 200, 300; DoF 1 at 150 and 300."""
    k = np.arange(GRID, dtype=float)
    a = np.where(k <= 100, k, np.where(k <= 200, 200 - k, np.where(k <= 300, k - 200, 400 - k)))
    b = np.where(k <= 150, k, np.where(k <= 300, 300 - k, k - 300))
    return np.stack([a, b], axis=1) * 0.1


def _watch(rest, ref_phase):
    w = PauseWatch(rest)
    w.observe(0.0, rest.hand[0], ref_phase, far)
    return w


def test_prior_still_by_hand():
    rest = _line(onset=0.1, rest=0.9, hand=_zigzag())
    w = _watch(rest, 0.3)                       # grid phase 120
    assert not w.prior_still(0.3, 0.0)          # 119..121: no turn
    assert not w.prior_still(0.4, 0.0)          # 120..160: DoF 1 turns (150), DoF 0 not
    assert w.prior_still(0.5, 0.0)              # 120..200: both (the band's last phase)
    assert not w.prior_still(0.2, 0.0)          # backwards 80..120: DoF 0 only (100)
    assert w.prior_still(0.2, 0.1)              # widened by 0.196: 40..199
    assert w.prior_still(0.3, 0.04)             # 88..152: 100 and 150
    assert not w.prior_still(0.3, 0.02)         # 104..136
    # the band is clipped to the reach: the onset ...
    assert _watch(rest, 0.2).prior_still(0.3, 0.05)                  # 40..160
    late = _line(onset=0.26, rest=0.9, hand=_zigzag())
    assert not _watch(late, 0.2).prior_still(0.3, 0.05)              # 104..160
    # ... and the rest phase
    assert _watch(rest, 0.4).prior_still(0.45, 0.05)                 # 120..220
    early = _line(onset=0.1, rest=0.45, hand=_zigzag())
    assert not _watch(early, 0.4).prior_still(0.45, 0.05)            # 120..180
    # a band outside the reach: no gate; a band of one grid phase: its own turns
    assert not _watch(_line(onset=0.5, rest=0.9, hand=_zigzag()), 0.2).prior_still(0.3, 0.0)
    assert _watch(rest, 0.75).prior_still(0.75, 0.0)                 # 300: both turn
    assert not _watch(rest, 0.5).prior_still(0.5, 0.0)               # 200: DoF 0 only
    # the band's first grid phase counts, the one before it not
    assert _watch(rest, 0.25).prior_still(0.375, 0.0)                # 100..150
    assert not _watch(rest, 0.2526).prior_still(0.375, 0.0)          # 101..150
    # from phase 0 (the first grid phase never turns)
    start = _line(onset=0.0, rest=0.9, hand=_zigzag())
    assert not _watch(start, 0.0).prior_still(0.3, 0.0)              # 0..120: DoF 0 only
    assert _watch(start, 0.0).prior_still(0.4, 0.0)                  # 0..160
    # without a prior hand table there is no gate
    bare = RestRegions(StillnessTest(np.ones(2), 1.0), 0.0, 0.9)
    assert PauseWatch(bare).prior_still(0.5, 1.0) is False


def test_the_filters_phase_std_widens_the_gate_in_observe():
    rest = _line(onset=0.1, rest=0.9, hand=_zigzag())
    y = rest.hand[120]
    for kw, paused in [({}, True), ({'phase_std': 0.0}, True), ({'phase_std': 0.1}, False)]:
        w = PauseWatch(rest)
        w.observe(0.0, y, 0.3, far, **kw)
        w.observe(0.1, y, 0.45, far, **kw)   # prior moved 6 in DoF 0; band 120..180 or wider
        assert w.paused is paused, kw


def test_prior_still_matches_the_slow_reference():
    rng = np.random.default_rng(17)
    for rest in (_line(onset=0.1, rest=0.9, hand=_zigzag()),
                 _line(onset=0.0, rest=math.inf, hand=_zigzag()),
                 _line(onset=0.3, rest=0.3, hand=_zigzag())):
        for _ in range(300):
            ref_phase, phase = rng.uniform(-0.05, 1.05, 2)
            std = rng.choice([0.0, 0.0, 0.01, 0.05, 0.3])
            w = _watch(rest, ref_phase)
            assert w.prior_still(phase, std) == ref_prior_still(rest, ref_phase, phase, std), (
                rest.onset_phase, rest.rest_phase, ref_phase, phase, std)
