"""The onset tempo (``bip_ros.core.stillness``: ``tempo_levels``, ``OnsetTempo``,
``tempo_step``, ``TEMPO_Z``): behaviours that mutation testing found unpinned. Prior hands
are made by hand (piecewise linear in the grid index, so their whitened distances from the
start, their fastest step and their crossings are known exactly) and partners move along a
direction whose whitened length is 1, so every expected level, crossing time and velocity
below is derived by hand. ``tempo_step`` runs on a recording stand-in filter.
"""
import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.stats import norm

from bip_ros.core import tempo as tp
from bip_ros.core.stillness import GRID, HeldSamples, RestRegions, StillnessTest
from bip_ros.core.tempo import OnsetTempo, TempoLevels, tempo_levels, tempo_step

N = GRID - 1
INV_VAR = np.array([4.0, 0.25])
DIRECTION = np.array([0.3, 1.6])          # whitened length 4 * 0.09 + 0.25 * 2.56 = 1
ORIGIN = np.array([1.0, -2.0])


def _profile(k):
    """The distance profile used by most cases (grid index k): 0 up to 100, then 0.1 per
    step to 5 at 150, one step of 0.4 to 5.4 at 151 (the fastest), 0.1 per step to 10.3 at
    200, then still."""
    return np.piecewise(k.astype(float), [k <= 100, (k > 100) & (k <= 150), (k > 150) & (k <= 200),
                                          k > 200],
                        [0.0, lambda k: 0.1 * (k - 100), lambda k: 5.4 + 0.1 * (k - 151), 10.3])


def _rest(dist, threshold=0.3025, rest_phase=0.7, inv_var=INV_VAR):
    """Rest regions of a 2-D prior hand at whitened distance ``dist`` (per grid index) from
    its start along DIRECTION."""
    hand = ORIGIN + np.asarray(dist, float)[:, None] * DIRECTION
    return RestRegions(StillnessTest(np.asarray(inv_var, float), threshold), 0.0, rest_phase,
                       hand, np.ones(2))


K = np.arange(GRID)


# ------------------------------------------------------------------------------ levels
def test_levels_by_hand():
    lv = tempo_levels(_rest(_profile(K)))
    # the onset distance sqrt(0.3025) = 0.55 is crossed half way from grid phase 105 (0.5)
    # to 106 (0.6); the fastest step is 150 -> 151, so mid-reach is the distance 5.4 at grid
    # phase 151
    assert lv.start2 == pytest.approx(0.3025, rel=1e-12)
    assert lv.mid2 == pytest.approx(5.4 ** 2, rel=1e-12)
    assert lv.start_phase == pytest.approx(105.5 / N, rel=1e-9)
    assert lv.mid_phase == pytest.approx(151 / N, rel=1e-9)


def test_the_fastest_step_is_searched_before_the_rest_phase_only():
    # a jump of 5 on the step 280 -> 281, just past rest_phase 0.7 (grid phase 280): ignored
    past = _profile(K) + np.where(K >= 281, 5.0, 0.0)
    lv = tempo_levels(_rest(past))
    assert lv.mid2 == pytest.approx(5.4 ** 2, rel=1e-12)
    assert lv.mid_phase == pytest.approx(151 / N, rel=1e-9)
    # with no end rest it is the reach's fastest step: the distance 15.3 at grid phase 281
    lv = tempo_levels(_rest(past, rest_phase=math.inf))
    assert lv.mid2 == pytest.approx(15.3 ** 2, rel=1e-12)
    assert lv.mid_phase == pytest.approx(281 / N, rel=1e-9)
    # the same jump one step earlier (279 -> 280, into rest_phase) counts
    into = _profile(K) + np.where(K >= 280, 5.0, 0.0)
    lv = tempo_levels(_rest(into))
    assert lv.mid2 == pytest.approx(15.3 ** 2, rel=1e-12)
    assert lv.mid_phase == pytest.approx(280 / N, rel=1e-9)
    # a reach that is all end rest (rest_phase 0): only the first step is looked at
    early = np.where(K >= 2, 5.0, np.where(K == 1, 0.1, 0.0))
    assert tempo_levels(_rest(early, rest_phase=0.0)) is None
    assert tempo_levels(_rest(early, rest_phase=2 / N)).mid2 == pytest.approx(25.0, rel=1e-12)


def test_a_reach_that_jumps_past_the_onset_distance():
    # 0 up to 99, 2 at 100 (the fastest step), then 0.1 per step: the onset distance 0.55 is
    # crossed 0.275 of the way into the step 99 -> 100, mid-reach is its end
    jump = np.where(K < 100, 0.0, 2.0 + 0.1 * (K - 100))
    lv = tempo_levels(_rest(jump))
    assert lv.start_phase == pytest.approx(99.275 / N, rel=1e-9)
    assert lv.mid_phase == pytest.approx(100 / N, rel=1e-9)
    assert lv.mid2 == pytest.approx(4.0, rel=1e-12)
    # the same on the very first step
    first = np.where(K < 1, 0.0, 2.0 + 0.1 * (K - 1))
    lv = tempo_levels(_rest(first))
    assert lv.start_phase == pytest.approx(0.275 / N, rel=1e-9)
    assert lv.mid_phase == pytest.approx(1 / N, rel=1e-9)
    # a zero onset distance is crossed at phase 0
    lv = tempo_levels(_rest(_profile(K), threshold=0.0))
    assert lv.start2 == 0.0 and lv.start_phase == 0.0
    assert lv.mid_phase == pytest.approx(151 / N, rel=1e-9)


def test_no_levels_where_the_fastest_point_is_not_past_the_onset_distance():
    # a jump to exactly the onset distance 0.5, then slower: mid-reach at the onset
    hand = np.where(K < 100, 0.0, 0.5 + 0.1 * (K - 100))[:, None]
    rest = RestRegions(StillnessTest(np.ones(1), 0.25), 0.0, 0.7, hand, np.ones(1))
    assert tempo_levels(rest) is None
    # just above it: levels
    rest = RestRegions(StillnessTest(np.ones(1), 0.2499), 0.0, 0.7, hand, np.ones(1))
    assert tempo_levels(rest).mid2 == pytest.approx(0.25, rel=1e-12)


def test_no_levels_without_rules_a_hand_table_or_a_positive_whitening():
    assert tempo_levels(_rest(_profile(K), threshold=math.inf)) is None
    bare = RestRegions(StillnessTest(INV_VAR, 0.3025), 0.0, 0.7)
    assert tempo_levels(bare) is None
    assert tempo_levels(_rest(_profile(K), inv_var=[4.0, 0.0])) is None
    assert tempo_levels(_rest(_profile(K), inv_var=[-4.0, 0.25])) is None
    assert tempo_levels(_rest(_profile(K))) is not None


# ------------------------------------------------------------------------- onset tempo
def _y(s):
    """The partner's hand at whitened distance ``s`` from ORIGIN."""
    return ORIGIN + s * DIRECTION


def _held(points, threshold=1.0):
    held = HeldSamples(StillnessTest(INV_VAR, threshold))
    for t, s in points:
        assert not held.moved(t, _y(s))
    return held


LEVELS = TempoLevels(1.0, 25.0, 0.3, 0.4)


def test_onset_tempo_by_hand():
    held = _held([(0.0, 0.0), (0.1, 0.2), (0.2, 0.5)])
    tempo = OnsetTempo.start(LEVELS, INV_VAR, held, 0.3, _y(3.0))
    # the onset distance 1 is crossed 0.5 / 2.5 of the way from 0.2 (0.5) to 0.3 (3.0)
    assert tempo.t_start == pytest.approx(0.22, rel=1e-12)
    assert tempo.done is False
    assert tempo.observe(0.4, _y(4.0)) is None and tempo.done is False
    # mid-reach distance 5 half way from 0.4 (4) to 0.5 (6): 0.1 of phase in 0.23 s
    assert tempo.observe(0.5, _y(6.0)) == pytest.approx(0.1 / 0.23, rel=1e-9)
    assert tempo.done is True


def test_the_first_observation_after_the_onset_interpolates_from_the_onset_one():
    held = _held([(0.0, 0.0), (0.1, 0.2), (0.2, 0.5)])
    tempo = OnsetTempo.start(LEVELS, INV_VAR, held, 0.3, _y(3.0))
    # 5 is 2 / 3 of the way from 0.3 (3) to 0.4 (6)
    assert tempo.observe(0.4, _y(6.0)) == pytest.approx(0.1 / (0.3 + 0.2 / 3 - 0.22), rel=1e-9)


def test_mid_reach_reached_exactly_counts():
    held = _held([(0.0, 0.0), (0.1, 0.2), (0.2, 0.5)])
    tempo = OnsetTempo.start(LEVELS, INV_VAR, held, 0.3, _y(3.0))
    assert tempo.observe(0.4, ORIGIN + np.array([1.5, 8.0])) == pytest.approx(0.1 / 0.18,
                                                                            rel=1e-9)


def test_the_onset_crossing_lies_in_the_last_interval():
    # a held hand already past the onset distance (a looser still test): the crossing is
    # taken at the last held time, not before it
    held = _held([(0.0, 0.0), (0.1, 1.5)], threshold=4.0)
    assert OnsetTempo.start(LEVELS, INV_VAR, held, 0.2, _y(3.0)).t_start == 0.1
    # an onset observation short of the onset distance: at its own time
    held = _held([(0.0, 0.0), (0.1, 0.5)])
    far_onset = TempoLevels(9.0, 25.0, 0.3, 0.4)
    assert OnsetTempo.start(far_onset, INV_VAR, held, 0.2, _y(2.0)).t_start == 0.2
    # no farther from the start than the last held hand: at its own time
    held = _held([(0.0, 0.0), (0.1, 0.8)])
    assert OnsetTempo.start(LEVELS, INV_VAR, held, 0.2, _y(-0.8)).t_start == 0.2


def test_a_step_that_gets_no_farther_is_timed_at_its_own_end():
    held = _held([(0.0, 0.0)])
    tempo = OnsetTempo.start(LEVELS, INV_VAR, held, 1.0, _y(6.0))   # crossed 1 at 1 / 6
    assert tempo.observe(1.5, _y(-6.0)) == pytest.approx(0.1 / (1.5 - 1 / 6), rel=1e-9)


def test_no_tempo_when_mid_reach_is_timed_at_or_before_the_onset():
    one_d = np.ones(1)
    held = HeldSamples(StillnessTest(one_d, 1.0))
    held.moved(0.0, np.zeros(1))
    tempo = OnsetTempo.start(LEVELS, one_d, held, 1.0, np.array([8.0]))
    assert tempo.t_start == 0.125                          # 1 / 8 of the way from 0 to 1
    # from 8 at 1.0 to 11 at 1.875, back-interpolated to 5: 1.0 - 0.875 = 0.125 exactly
    assert tempo.observe(1.875, np.array([11.0])) is None and tempo.done


def test_no_onset_tempo_without_levels_or_held_observations():
    held = _held([(0.0, 0.0)])
    assert OnsetTempo.start(None, INV_VAR, held, 0.1, _y(3.0)) is None
    assert OnsetTempo.start(LEVELS, INV_VAR, HeldSamples(held.test), 0.1, _y(3.0)) is None


# -------------------------------------------------------------------------- tempo step
def _filt(tempo, t, mu_v, std):
    clips = []
    f = SimpleNamespace(_tempo=tempo, time=t, phase_velocity_std=std, clips=clips)
    f._clip = lambda: clips.append(True)
    return f, np.array([0.35, mu_v, 0.0])


def _started():
    held = _held([(0.0, 0.0), (0.1, 0.2), (0.2, 0.5)])
    return OnsetTempo.start(LEVELS, INV_VAR, held, 0.3, _y(3.0))


def _tempo_of_started():
    """The tempo of _started() at (0.4, 4) then (0.5, 6): 0.1 / 0.23 (test_onset_tempo_by_hand),
    bit for bit as a twin measures it."""
    twin = _started()
    twin.observe(0.4, _y(4.0))
    return twin.observe(0.5, _y(6.0))


V = _tempo_of_started()


def test_tempo_z_is_the_two_sided_95_percent_quantile():
    assert V == pytest.approx(0.1 / 0.23, rel=1e-9)
    assert tp.TEMPO_Z == pytest.approx(norm.ppf(0.975), rel=1e-12)


def test_tempo_step_waits_then_raises_the_velocity_above_its_interval_once():
    tempo = _started()
    f, mu = _filt(tempo, 0.4, 0.1, 0.1)
    tempo_step(f, mu, _y(4.0))                   # not yet at mid-reach
    assert f._tempo is tempo and mu.tolist() == [0.35, 0.1, 0.0] and not f.clips
    f.time = 0.5
    tempo_step(f, mu, _y(6.0))                   # V - 0.1 = 0.33 > 1.96 * 0.1
    assert f._tempo is None and mu.tolist() == [0.35, V, 0.0] and f.clips == [True]


def test_tempo_step_keeps_a_velocity_within_or_above_the_interval():
    for mu_v, std in [(V - 0.15, 0.1), (V + 0.2, 0.1), (V, 0.0)]:
        tempo = _started()
        tempo.observe(0.4, _y(4.0))
        f, mu = _filt(tempo, 0.5, mu_v, std)
        tempo_step(f, mu, _y(6.0))
        assert f._tempo is None and mu.tolist() == [0.35, mu_v, 0.0] and not f.clips, (mu_v, std)
    # just above the interval: replaced
    tempo = _started()
    tempo.observe(0.4, _y(4.0))
    f, mu = _filt(tempo, 0.5, V - 0.2, 0.1)
    tempo_step(f, mu, _y(6.0))
    assert mu[1] == pytest.approx(V, rel=1e-12) and f.clips == [True]


def test_tempo_step_drops_a_measurement_that_gave_no_tempo():
    one_d = np.ones(1)
    held = HeldSamples(StillnessTest(one_d, 1.0))
    held.moved(0.0, np.zeros(1))
    f, mu = _filt(OnsetTempo.start(LEVELS, one_d, held, 1.0, np.array([8.0])), 1.875, 0.1, 0.0)
    tempo_step(f, mu, np.array([11.0]))
    assert f._tempo is None and mu.tolist() == [0.35, 0.1, 0.0] and not f.clips
