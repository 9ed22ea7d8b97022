"""The still-hand rules' building blocks (bip_ros.core.stillness): the rest regions, the
still-hand test, the held observations, the onset replay and the arrival step. Behaviours
that mutation testing found unpinned, each against a slow reference written here (explicit
loops over the phase grid, chi-square quantiles from scipy) or a recording stand-in filter
that logs the calls ``replay_onset`` and ``arrive`` make. ``PauseWatch`` is not covered here.
"""
import math
import re
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.stats import chi2

from bip_ros.core import stillness as st
from bip_ros.core.model import BipModel
from bip_ros.core.stillness import (GRID, HeldSamples, RestRegions, StillnessTest, arrive,
                                    replay_onset, rest_regions)
from bip_ros.core.synthetic import make_demos


@pytest.fixture(scope='module')
def model():
    demos = make_demos(n_demos=12, n_obs=2, n_ctl=2, seed=2, base_len=50)[0]
    m = BipModel.train(demos, slice(0, 2), n_basis=8, sample_rate_hz=30.0)
    # still starts and ends: hold the first and last samples of every demonstration
    padded = [np.concatenate([np.repeat(d[:1], 15, 0), d, np.repeat(d[-1:], 15, 0)]) for d in demos]
    return m, BipModel.train(padded, slice(0, 2), n_basis=12, sample_rate_hz=30.0)


def rounded(x):
    """Nested tuples / lists with every float rounded to 9 digits (exact comparison)."""
    if isinstance(x, (list, tuple)):
        return [rounded(v) for v in x]
    return round(x, 9) if isinstance(x, float) and not isinstance(x, bool) else x


def ref_prior_hand(m, phases):
    sl = m.weight_slices()
    out = np.empty((len(phases), m.observed_idx.size))
    for i, p in enumerate(phases):
        for j, d in enumerate(m.observed_idx):
            out[i, j] = m.offset[d] + m.scale[d] * float(m.bases[d].values(p)[0] @ m.mean_w[sl[d]])
    return out


# ------------------------------------------------------------------- thresholds and tests
@pytest.mark.parametrize('bad', [-0.1, 1.0, 1.5, math.nan, math.inf])
def test_a_false_alarm_outside_0_1_is_refused(bad):
    with pytest.raises(ValueError, match=r'^false_alarm must lie in \[0, 1\), got '
                                         + re.escape(str(bad)) + '$'):
        st.stillness_threshold(bad, 2)


def test_thresholds_are_the_chi_square_quantiles():
    assert st.stillness_threshold(0.0, 3) == math.inf
    assert st.stillness_threshold(1e-3, 3) == pytest.approx(chi2.ppf(1 - 1e-3, 3), rel=1e-9)
    assert st.stillness_threshold(0.5, 1) == pytest.approx(chi2.ppf(0.5, 1), rel=1e-9)
    assert st.stillness_threshold(0.999, 2) > 0.0
    assert st.arrival_threshold(2) == pytest.approx(chi2.ppf(0.95, 2), rel=1e-9)
    assert st.arrival_threshold(3, 0.2) == pytest.approx(chi2.ppf(0.8, 3), rel=1e-9)
    assert st.ARRIVAL_LEVEL == 0.05 and GRID == 401 and st.HOLD_CAPACITY == 256


def test_stillness_test_is_a_whitened_squared_distance_with_a_strict_bound():
    t = StillnessTest(np.array([1.0, 4.0]), 2.0)
    assert t.distance2([1.0, 0.5], np.zeros(2)) == 2.0
    assert not t.moved([1.0, 0.5], np.zeros(2))           # equal to the bound: still
    assert t.moved([1.0, 0.51], np.zeros(2))
    assert t.distance2([3.0, 1.0], np.array([1.0, 1.5])) == 4.0 + 1.0


# ------------------------------------------------------------------------- model tables
def test_prior_observed_mean_and_final_spread(model):
    m, _ = model
    ph = np.array([0.0, 0.13, 0.5, 1.0])
    np.testing.assert_allclose(st.prior_observed_mean(m, ph), ref_prior_hand(m, ph), rtol=1e-12)
    np.testing.assert_allclose(st.final_spread(m), m.noise_var[:2] * m.scale[:2] ** 2)


def test_observation_scatter_divides_the_chosen_scale_out(model):
    m, _ = model
    base = m.noise_var[:2] * m.scale[:2] ** 2
    untuned = replace(m, training={**m.training, 'noise_inflation': 25.0}, noise_tuning={})
    np.testing.assert_allclose(st.observation_scatter(untuned), base / 25.0, rtol=1e-12)
    none = replace(m, training={}, noise_tuning={})
    np.testing.assert_allclose(st.observation_scatter(none), base, rtol=1e-12)
    tuned = replace(m, training={'noise_inflation': 25.0}, noise_tuning={
        'chosen': {'scales': {'a': 4.0, 'b': 10.0}},
        'groups': {'a': [m.dof_names[0]], 'b': [m.dof_names[1]], 'c': ['nothing']}})
    np.testing.assert_allclose(st.observation_scatter(tuned), base / [4.0, 10.0], rtol=1e-12)
    partial = replace(tuned, noise_tuning={'chosen': {'scales': {'a': 4.0}},
                                           'groups': {'a': [m.dof_names[0]],
                                                      'b': [m.dof_names[1]]}})
    np.testing.assert_allclose(st.observation_scatter(partial), base / [4.0, 1.0], rtol=1e-12)
    no_groups = replace(tuned, noise_tuning={'chosen': {'scales': {'a': 4.0}}})
    np.testing.assert_allclose(st.observation_scatter(no_groups), base / 25.0, rtol=1e-12)
    ints = replace(m, noise_var=np.array([2, 3, 1, 1]), scale=np.ones(4), training={},
                   noise_tuning={})
    np.testing.assert_array_equal(st.observation_scatter(ints), [2.0, 3.0])
    assert m.noise_var[0] == replace(m).noise_var[0]      # the model's array is not divided


# ------------------------------------------------------------------------- rest regions
@pytest.mark.parametrize('which, fa', [(0, 1e-3), (1, 1e-3), (1, 0.2), (1, 1e-9)])
def test_rest_regions_are_the_first_move_and_the_last_arrival_on_the_grid(model, which, fa):
    m = model[which]
    r = rest_regions(m, fa)
    var = st.observation_scatter(m)
    thr = chi2.isf(fa, 2)
    ph = np.linspace(0.0, 1.0, GRID)
    hand = ref_prior_hand(m, ph)
    spread = m.noise_var[:2] * m.scale[:2] ** 2
    moved = [float(((h - hand[0]) ** 2 / (2 * var)).sum()) > thr for h in hand]
    away = [float(((h - hand[-1]) ** 2 / spread).sum()) > thr for h in hand]
    onset = ph[moved.index(True)] if any(moved) else 0.0
    last = max(i for i, a in enumerate(away) if a) if any(away) else None
    rest = ph[min(last + 1, GRID - 1)] if last is not None else math.inf
    assert r.onset_phase == onset and r.rest_phase == max(rest, onset)
    assert r.test.threshold == pytest.approx(thr, rel=1e-12)
    np.testing.assert_allclose(r.test.inv_var, 1.0 / (2.0 * var), rtol=1e-12)
    np.testing.assert_allclose(r.hand, hand, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(r.end_inv_var, 1.0 / spread, rtol=1e-12)
    assert r.enabled
    if which == 1 and fa == 1e-3:
        assert 0.0 < r.onset_phase < r.rest_phase < 1.0        # the padded demos rest at both ends


def test_rest_regions_with_the_given_scatter_and_without_rules(model):
    m = model[1]
    var = np.array([1e-4, 4e-4])
    r = rest_regions(m, 1e-3, var)
    np.testing.assert_allclose(r.test.inv_var, 1.0 / (2.0 * var))
    off = rest_regions(m, 0.0)
    assert (off.onset_phase, off.rest_phase, off.hand, off.end_inv_var) == (0.0, math.inf,
                                                                           None, None)
    assert not off.enabled and off.test.threshold == math.inf
    flat = replace(m, noise_var=m.noise_var * 1e12)    # nothing moves, everything is the end
    r = rest_regions(flat, 1e-3)
    assert r.onset_phase == 0.0 and r.rest_phase == math.inf
    sharp = replace(m, noise_var=m.noise_var * 1e-12)   # away from the end until the last phase
    assert rest_regions(sharp, 1e-3).rest_phase == 1.0
    r = rest_regions(m, 1e-3, np.array([1e9, 1e9]))    # never leaves its start; arrives
    assert r.onset_phase == 0.0 and 0.0 < r.rest_phase < 1.0


def _line():
    hand = np.stack([np.linspace(0.0, 4.0, GRID), np.zeros(GRID)], axis=1)
    return RestRegions(StillnessTest(np.array([1.0, 1.0]), 1.0), 0.1, 0.9, hand,
                       np.array([4.0, 1.0]))


def test_prior_hand_is_the_nearest_grid_phase_clamped_to_0_1():
    r = _line()
    step = 1.0 / (GRID - 1)
    assert r.prior_hand(0.5)[0] == r.hand[200, 0]
    assert r.prior_hand(0.49 * step)[0] == 0.0
    assert r.prior_hand(0.51 * step)[0] == r.hand[1, 0]
    assert r.prior_hand(-2.0)[0] == 0.0 and r.prior_hand(3.0)[0] == 4.0
    assert r.prior_hand(1.0)[0] == 4.0


def test_at_end_is_within_the_filters_noise_of_the_end_hand():
    r = _line()
    assert r.at_end([3.5, 0.0])                       # 0.25 * 4 = 1: on the bound, at the end
    assert not r.at_end([3.49, 0.0])
    assert r.at_end([4.0, 1.0]) and not r.at_end([4.0, 1.01])
    assert r.at_end([1.0, 0.0], end=np.array([1.2, 0.0]))
    assert not r.at_end([4.0, 0.0], end=np.array([1.2, 0.0]))


def test_still_since_and_enabled():
    r = _line()
    assert r.enabled
    assert not r.still_since(np.zeros(2), None)
    assert r.still_since(np.array([1.0, 0.0]), np.zeros(2))       # distance 1: still
    assert not r.still_since(np.array([1.0, 0.1]), np.zeros(2))
    assert not replace(r, test=StillnessTest(np.ones(2), math.inf)).enabled


def test_end_time_and_end_velocity():
    assert RestRegions.end_time(2.0, 0.25, 0.5) == 2.0 + 1.5
    assert RestRegions.end_time(2.0, 1.2, 0.5) == 2.0
    assert RestRegions.end_velocity(0.6, 3.0, 5.0) == pytest.approx(0.2)
    assert RestRegions.end_velocity(0.6, 4.5, 5.0) == pytest.approx(0.8)   # under a second left
    assert RestRegions.end_velocity(0.6, 5.0, 5.0) == 0.0
    assert RestRegions.end_velocity(0.6, 6.0, 5.0) == 0.0


# ------------------------------------------------------------------------- held samples
def test_held_samples_keep_every_still_hand_and_thin_when_full():
    t = StillnessTest(np.ones(1), 1.0)
    h = HeldSamples(t, capacity=4)
    for k in range(4):
        assert not h.moved(0.1 * k, np.array([0.2 * k]))
    assert h.times == pytest.approx([0.0, 0.1, 0.2, 0.3])
    assert not h.moved(0.4, [0.9])                             # full: every other dropped
    assert h.times == pytest.approx([0.0, 0.2, 0.4])
    assert rounded([v.tolist() for v in h.values]) == [[0.0], [0.4], [0.9]]
    assert h.moved(0.5, np.array([1.01]))                      # against the first value
    assert len(h.times) == 3                                    # a move is not kept
    y = np.array([0.5])
    h.moved(0.6, y)
    y[0] = 99.0
    assert h.values[-1][0] == 0.5                               # a copy
    assert isinstance(h.times[-1], float)
    assert HeldSamples(t).capacity == 256


def test_waited_long_is_the_prior_rest_at_the_mean_pace():
    h = HeldSamples(StillnessTest(np.ones(1), 1.0))
    assert h.waited_long(5.0, 0.0, 0.0, 0.5)              # nothing held, no rest: long
    assert not h.waited_long(5.0, 0.0, 0.1, 0.5)
    h.moved(1.0, [0.0])
    assert h.waited_long(5.0, 0.0, 0.2, 0.05)             # 4 s x 0.05 = 0.2: just long
    assert not h.waited_long(5.0, 0.0, 0.2001, 0.05)
    assert h.waited_long(5.0, 0.3, 0.2, 1e-6)              # started past the onset


def test_replay_steps():
    h = HeldSamples(StillnessTest(np.ones(1), 10.0))
    for t in (1.0, 2.0, 3.0, 4.0):
        h.moved(t, [t])
    # rest before the onset: (0.3 - 0.1) / 0.1 = 2 s before t_onset 5: from t = 3 on in time
    steps = list(h.replay(5.0, 0.1, 0.3, 0.1))
    assert rounded([(dt, None if y is None else float(y[0]), s) for dt, y, s in steps]) == \
        rounded([(0.0, 1.0, True), (0.0, 2.0, True), (0.0, 3.0, False),
                       (1.0, 4.0, False), (1.0, None, False)])
    quick = list(h.replay(5.0, 0.1, 0.3, 100.0))          # a short rest: all at the start
    assert [s for _, _, s in quick] == [True] * 4 + [False]
    assert quick[-1][0] == pytest.approx(5.0 - (5.0 - 0.2 / 100.0))
    slow = list(h.replay(5.0, 0.1, 0.3, 0.01))            # rest 20 s: all in real time
    assert rounded([(dt, s) for dt, _, s in slow]) == rounded([(0.0, False), (1.0, False),
                                                            (1.0, False), (1.0, False),
                                                            (1.0, False)])
    past = list(h.replay(5.0, 0.5, 0.3, 0.1))             # past the onset: no rest
    assert [s for _, _, s in past] == [True] * 4 + [False] and past[-1][0] == 0.0
    empty = list(HeldSamples(h.test).replay(5.0, 0.1, 0.3, 0.1))
    assert empty == [(0.0, None, False)]


# --------------------------------------------------------- replay_onset, arrive (stand-in)
class Recorder:
    """What replay_onset reads and calls of a filter, with every call logged."""

    def __init__(self, held, time, phase):
        self._held, self.time, self.phase, self.waiting = held, time, phase, True
        self.log = []

    def predict(self, dt):
        self.log.append(('predict', dt, self.waiting, self._held))
        self.time += dt

    def _update(self, y, at_start):
        self.log.append(('update', float(y[0]), at_start))


def test_replay_onset_runs_the_held_steps_through_the_filter():
    h = HeldSamples(StillnessTest(np.ones(1), 10.0))
    for t in (1.0, 2.0, 3.0, 4.0):
        h.moved(t, [t])
    f = Recorder(h, 5.0, 0.1)
    rest = SimpleNamespace(onset_phase=0.3)
    long_wait, onset = replay_onset(f, rest, 0.1)
    assert (long_wait, onset) == (True, 0.3)
    assert not f.waiting and f._held is None and f.time == 5.0
    want = [('predict', 0.0), ('update', 1.0, True), ('predict', 0.0), ('update', 2.0, True),
            ('predict', 0.0), ('update', 3.0, False), ('predict', 1.0), ('update', 4.0, False),
            ('predict', 1.0)]
    got = [e[:3] if e[0] == 'update' else e[:2] for e in f.log]
    assert rounded(got) == rounded(want)
    assert all(e[2] is False and e[3] is None for e in f.log if e[0] == 'predict')
    g = Recorder(HeldSamples(h.test), 5.0, 0.5)            # started past the onset phase
    g._held.moved(4.5, [0.0])
    assert replay_onset(g, rest, 0.1) == (True, 0.5)
    s = Recorder(HeldSamples(h.test), 5.0, 0.1)             # a short wait
    s._held.moved(4.5, [0.0])
    assert replay_onset(s, rest, 0.1) == (False, 0.3)
    assert rounded([e[:2] for e in s.log]) == rounded([('predict', 0.0), ('update', 0.0),
                                                    ('predict', 0.5)])


def _arriving(phase, since, now, rest_phase=0.8, v0=0.5):
    rest = SimpleNamespace(rest_phase=rest_phase, end_time=RestRegions.end_time)
    return SimpleNamespace(_rest=rest, model=SimpleNamespace(phase_velocity_mean=v0),
                           _pause=SimpleNamespace(since=since), time=now,
                           _end_ref=None, _end_still=False, _t_end=None), np.array([phase, 0.1])


def test_arrive_jumps_to_the_end_rest_at_the_mean_pace_from_the_stop():
    f, mu = _arriving(0.5, since=2.0, now=2.1)
    y = np.array([1.0, 2.0])
    arrive(f, mu, y)
    assert mu.tolist() == [0.8, 0.1]
    assert f._end_ref.tolist() == [1.0, 2.0] and f._end_still is True
    y[0] = 9.0
    assert f._end_ref[0] == 1.0                            # a copy
    assert f._t_end == pytest.approx(2.0 + 0.2 / 0.5)
    f, mu = _arriving(0.5, since=2.0, now=3.0)             # the end from the stop is over: from now
    arrive(f, mu, y)
    assert f._t_end == pytest.approx(3.0 + 0.2 / 0.5)
    f, mu = _arriving(0.5, since=2.0, now=2.4)             # ... or is now
    arrive(f, mu, y)
    assert f._t_end == pytest.approx(2.4 + 0.2 / 0.5)
    f, mu = _arriving(0.9, since=1.0, now=5.0)             # past the rest phase: kept
    arrive(f, mu, y)
    assert mu[0] == 0.9 and f._t_end == pytest.approx(5.0 + 0.1 / 0.5)
    f, mu = _arriving(1.3, since=1.0, now=1.5)
    arrive(f, mu, y)
    assert mu[0] == 1.0 and f._t_end == pytest.approx(1.5)
    f, mu = _arriving(0.5, since=1.0, now=1.5, rest_phase=1.4)
    arrive(f, mu, y)
    assert mu[0] == 1.0
