"""The mid-reach pause rule (``bip_ros.core.pause.PauseWatch``) and its hooks in both
filters (issue 11): a partner who stops in the reach gets a held phase and a phase velocity
of 0; the filters go on from the held state when the hand moves again."""

import numpy as np
import pytest

from bip_ros.core.ebip import EnsembleBipFilter, EnsembleConfig
from bip_ros.core.filter import BipFilter
from bip_ros.core.filter_config import FilterConfig
from bip_ros.core.model import BipModel
from bip_ros.core.pause import PauseWatch, turning_points
from bip_ros.core.stillness import GRID, RestRegions, StillnessTest, rest_regions
from bip_ros.core.synthetic import make_demos

RATE = 30.0


def _regions(rest_phase=0.8):
    """A 1-D prior hand moving linearly from 0 to 1 over phases [0, 1]: threshold 1 on
    squared distance (inv_var 1), so a move of more than 1 counts."""
    hand = np.linspace(0.0, 10.0, GRID)[:, None]
    return RestRegions(StillnessTest(np.ones(1), 1.0), 0.0, rest_phase, hand, np.ones(1))


def _end_at(end, var=0.1):
    """``end_score`` of a filter that predicts the reach to end at ``end`` with posterior plus
    noise variance ``var``."""
    return lambda y: float(((np.asarray(y) - end) ** 2 / var).sum())


_far_end = _end_at(100.0)


def test_still_hand_where_the_prior_moves_is_a_pause_and_motion_ends_it():
    w = PauseWatch(_regions())
    assert w.observe(0.0, np.array([2.0]), 0.2, _far_end) == 0.0 and not w.paused
    # the prior hand moves 0.5 from phase 0.2 to 0.25: within the test, no pause yet
    assert w.observe(0.1, np.array([2.0]), 0.25, _far_end) == 0.0 and not w.paused
    # ... 1.5 by phase 0.35: the still hand is not where the filter's pace puts it
    assert w.observe(0.2, np.array([2.0]), 0.35, _far_end) == 0.0 and w.paused
    assert w.observe(1.0, np.array([2.5]), 0.35, _far_end) == 0.0 and w.paused
    assert w.observe(1.7, np.array([3.2]), 0.35, _far_end) == pytest.approx(1.5)
    assert not w.paused and not w.timed_out


def test_a_hand_moving_with_the_prior_is_no_pause():
    w = PauseWatch(_regions())
    for k in range(40):                       # the hand at the prior's pace, 0.4 per sample
        phase = 0.01 * k
        assert w.observe(0.1 * k, np.array([10.0 * phase]), phase, _far_end) == 0.0
        assert not w.paused


def test_no_pause_in_the_end_rest_nor_at_the_filters_end_hand():
    w = PauseWatch(_regions(rest_phase=0.3))
    w.observe(0.0, np.array([2.0]), 0.2, _far_end)
    w.observe(0.2, np.array([2.0]), 0.35, _far_end)       # past rest_phase: the end rule's
    assert not w.paused
    # chi-square 0.95 quantile, 1 degree of freedom: 3.84
    assert w.arrival == pytest.approx(3.841, abs=1e-3)
    w = PauseWatch(_regions())
    w.observe(0.0, np.array([2.0]), 0.2, _end_at(2.5))
    w.observe(0.2, np.array([2.0]), 0.35, _end_at(2.5))      # 0.5 short, score 2.5: arrived
    assert not w.paused
    w.observe(0.3, np.array([2.0]), 0.35, _end_at(2.5, var=0.05))  # score 5: not there yet
    assert w.paused


def test_a_pause_past_the_deadline_times_out():
    w = PauseWatch(_regions())
    w.observe(0.0, np.array([2.0]), 0.2, _far_end, deadline=5.0)
    w.observe(0.2, np.array([2.0]), 0.35, _far_end, deadline=5.0)
    assert w.paused
    assert w.observe(4.9, np.array([2.0]), 0.35, _far_end, deadline=5.0) == 0.0 and w.paused
    assert w.observe(5.0, np.array([2.0]), 0.35, _far_end, deadline=5.0) == 0.0
    assert w.timed_out and not w.paused
    w.observe(5.1, np.array([2.0]), 0.35, _far_end, deadline=5.0)
    assert not w.timed_out and w.arrived                    # reported once
    w.observe(5.2, np.array([3.5]), 0.2, _far_end, deadline=5.0)      # moved
    w.observe(5.3, np.array([3.5]), 0.35, _far_end, deadline=5.0)
    assert not w.paused                                     # arrived: no pause any more


# ---------------------------------------------------------------- in the filters
@pytest.fixture(scope='module')
def model():
    demos = make_demos(n_demos=30, n_obs=2, n_ctl=3, seed=5)[0]
    return BipModel.train(demos, slice(0, 2), n_basis=8, sample_rate_hz=RATE)


def _hand(model, phase):
    sl = model.weight_slices()
    z = [model.bases[d].values(np.array([phase]))[0] @ model.mean_w[sl[d]]
         for d in model.observed_idx]
    return model.from_scaled(np.array(z), model.observed_idx)


def _filters(model, phase):
    return [BipFilter(model, FilterConfig(initial_phase=phase, pause_hold=True)),
            EnsembleBipFilter(model, EnsembleConfig(initial_phase=phase, ensemble_size=64,
                                                    pause_hold=True))]


@pytest.mark.parametrize('which', [0, 1])
def test_filter_holds_the_phase_while_the_hand_is_stopped_in_the_reach(model, which):
    reg = rest_regions(model, 1e-3)
    start = reg.onset_phase
    filt = _filters(model, start)[which]
    v0 = model.phase_velocity_mean
    k, y = 0, None
    for k in range(200):                                     # reach at the prior's pace ...
        y = _hand(model, start + 0.5 * k * v0 / RATE)
        filt.assimilate(y, 0.0 if k == 0 else 1.0 / RATE)
        if 0.5 * k * v0 / RATE > 0.3 * (reg.rest_phase - start):
            break
    assert not filt.paused
    t_end = filt._t_end
    held = None
    for j in range(60):                                      # ... then 2 s still
        filt.assimilate(y, 1.0 / RATE)
        if filt.paused:
            if held is None:
                held, n_up, t0 = filt.mean().copy(), filt.n_updates, filt.time
            assert filt.phase_velocity == 0.0
            np.testing.assert_array_equal(filt.mean(), held)
            assert filt.n_updates == n_up                    # still samples are skipped
    assert held is not None and filt.paused and filt.phase < reg.rest_phase
    filt.assimilate(_hand(model, start + 0.5 * (k + 1) * v0 / RATE) + 0.5, 1.0 / RATE)
    assert not filt.paused and filt.phase_velocity > 0.0
    assert filt._t_end == pytest.approx(t_end + filt.time - t0, abs=1e-9)   # moved by the pause


def test_pause_hold_is_on_by_default_and_off_when_asked(model):
    assert FilterConfig().pause_hold and EnsembleConfig().pause_hold
    for on in (False, True):
        for filt in (BipFilter(model, FilterConfig(initial_phase=0.3, pause_hold=on)),
                     EnsembleBipFilter(model, EnsembleConfig(initial_phase=0.3, ensemble_size=16,
                                                             pause_hold=on))):
            assert (filt._pause is not None) is on


def test_end_score_is_the_posterior_predictive_distance_of_the_end_hand(model):
    """EKF: ``(y - h(1))' (H1 P H1' + R)^-1 (y - h(1))`` from the full covariance; eBIP: the
    same from the members' spread (agreeing with the EKF's within sampling error)."""
    reg = rest_regions(model, 1e-3)
    ekf = BipFilter(model, FilterConfig(initial_phase=reg.onset_phase, full_covariance=True))
    ebip = EnsembleBipFilter(model, EnsembleConfig(initial_phase=reg.onset_phase,
                                                   ensemble_size=2000, seed=3))
    for k in range(10):
        y = _hand(model, reg.onset_phase + 0.01 * k)
        for f in (ekf, ebip):
            f.assimilate(y, 0.0 if k == 0 else 1.0 / RATE)
    y = _hand(model, 0.5 * (reg.onset_phase + reg.rest_phase))
    sl, obs = model.weight_slices(), model.observed_idx
    H = np.zeros((obs.size, 2 + model.n_weights))
    for i, d in enumerate(obs):
        H[i, 2 + np.arange(model.n_weights)[sl[d]]] = model.bases[d].values(np.ones(1))[0]
    e = model.to_scaled(y, obs) - H @ ekf.mean()
    S = H @ ekf.covariance() @ H.T + np.diag(model.noise_var[obs])
    dense = float(e @ np.linalg.solve(S, e))
    assert ekf._end_score(y) == pytest.approx(dense, rel=1e-9)
    assert ebip._end_score(y) == pytest.approx(dense, rel=0.15)
    assert ekf._end_score(_hand(model, 1.0)) < dense


def test_rules_off_never_pause(model):
    filt = BipFilter(model, FilterConfig(initial_phase=0.3, stillness_false_alarm=0.0,
                                         pause_hold=True))
    y = _hand(model, 0.3)
    for k in range(60):
        filt.assimilate(y, 0.0 if k == 0 else 1.0 / RATE)
        assert not filt.paused
    assert filt._pause is None and filt.n_updates == 60


def test_pause_outlasting_the_deadline_is_an_arrival(model):
    reg = rest_regions(model, 1e-3)
    phase = 0.5 * (reg.onset_phase + reg.rest_phase)
    filt = BipFilter(model, FilterConfig(initial_phase=phase, pause_hold=True))
    filt._t_end = 1.0                                        # the demonstrations' end: 1 s
    y = _hand(model, phase)
    k = 0
    while not filt.paused:
        filt.assimilate(y, 0.0 if k == 0 else 1.0 / RATE)
        k += 1
        assert k < 30
    while filt.time < 1.0:
        filt.assimilate(y, 1.0 / RATE)
    assert not filt.paused and filt._end_still
    assert filt.phase >= reg.rest_phase     # the arrival's own sample does not pull it back
    v0 = model.phase_velocity_mean
    # the end rest from rest_phase on at the mean pace from the stop, or from now if over
    t_end = filt._pause.since + (1.0 - reg.rest_phase) / v0
    assert t_end > filt.time
    assert filt._t_end == pytest.approx(t_end, rel=1e-12)
    assert filt.phase_velocity >= (1.0 - filt.phase) / (filt._t_end - filt.time) * (1 - 1e-9)


@pytest.mark.parametrize('which', [0, 1])
def test_the_arrivals_own_sample_learns_only_the_weights(model, which):
    """Both filters (the rules are one function, ``rules.update_with_rules``): the sample at
    which a pause times out is conditioned at a known phase (EKF ``known_phase``, eBIP
    ``at_start``), every other update learns the phase too; the pause rule is given the
    filter's phase std of the moment (its band below ``rest_phase``)."""
    reg = rest_regions(model, 1e-3)
    phase = 0.5 * (reg.onset_phase + reg.rest_phase)
    filt = _filters(model, phase)[which]
    filt._t_end = 1.0                                        # the demonstrations' end: 1 s
    known, stds = [], []
    update, observe = filt._update, filt._pause.observe

    def record_update(y, flag):
        known.append(bool(flag))
        update(y, flag)

    def record_observe(*args):
        stds.append((args[5] if len(args) > 5 else None, filt.phase_std))
        return observe(*args)

    filt._update, filt._pause.observe = record_update, record_observe
    y = _hand(model, phase)
    timed_out_at = None
    for k in range(60):
        filt.assimilate(y, 0.0 if k == 0 else 1.0 / RATE)
        if filt._pause.timed_out:
            timed_out_at = len(known) - 1
    assert timed_out_at is not None and filt.time > 1.0
    assert known[timed_out_at] and known.count(True) == 1 and len(known) > timed_out_at + 1
    assert stds and all(got == want for got, want in stds)


# ---------------------------------------------------------------- partial observation
@pytest.fixture(scope='module')
def stroke():
    """A stroke observed in x only (like the handwritten set): x = a sin(2 pi phase) turns at
    phases 0.25 and 0.75 while the controlled y goes on."""
    rng = np.random.default_rng(11)
    demos = []
    for _ in range(30):
        T = int(rng.uniform(75, 105))
        ph = np.linspace(0.0, 1.0, T)
        x = rng.normal(1.0, 0.1) * np.sin(2 * np.pi * ph) + 0.03 * rng.standard_normal(T)
        demos.append(np.stack([x, ph + 0.01 * rng.standard_normal(T)], axis=1))
    return BipModel.train(demos, slice(0, 1), n_basis=10, sample_rate_hz=RATE)


def _still_watch(rest, y, phases, phase_std, gate):
    """Whether a hand held at ``y`` while the filter's phase runs through ``phases`` is taken
    for a pause (``gate`` False: without the prior's turning points)."""
    w = PauseWatch(rest)
    if not gate:
        w._turns = None
    paused = []
    for k, phase in enumerate(phases):
        w.observe(k / RATE, y, phase, _far_end, phase_std=phase_std)
        paused.append(w.paused)
    return any(paused)


def test_the_prior_holds_a_partial_observation_still_at_its_turning_points(stroke):
    rest = rest_regions(stroke, 1e-3)
    turns = np.linspace(0.0, 1.0, GRID)[turning_points(rest.hand)[:, 0]]
    assert turns.size == 2 and np.allclose(turns, [0.25, 0.75], atol=0.03)
    # x still at its turning point while the filter's phase runs on from before it (lagging
    # by up to 0.1, 2.5 of its phase stds): a pause to the bare rule, none once the
    # prior's turning points are consulted
    y = _hand(stroke, 0.25)
    phases = np.linspace(0.15, 0.24, 10)
    assert _still_watch(rest, y, phases, 0.04, gate=False)
    assert not _still_watch(rest, y, phases, 0.04, gate=True)
    # the same lag with a phase std too small to reach the turning point: a pause
    assert _still_watch(rest, y, phases, 0.001, gate=True)
    # x still where the prior's x moves fast (phase 0.45): a pause either way
    y = _hand(stroke, 0.45)
    phases = np.linspace(0.45, 0.57, 13)
    assert _still_watch(rest, y, phases, 0.04, gate=False)
    assert _still_watch(rest, y, phases, 0.04, gate=True)


def test_a_straight_reach_has_no_turning_point_between_its_rests(model):
    rest = rest_regions(model, 1e-3)
    ph = np.linspace(0.0, 1.0, GRID)
    reach = (ph >= rest.onset_phase) & (ph <= rest.rest_phase)
    assert not turning_points(rest.hand)[reach].all(axis=1).any()


def test_both_filters_follow_a_partial_observation_through_its_turning_point(stroke):
    """The prior mean stroke at the prior's pace, filtered with the rule on: never paused."""
    v0 = stroke.phase_velocity_mean
    for filt in (BipFilter(stroke, FilterConfig(pause_hold=True)),
                 EnsembleBipFilter(stroke, EnsembleConfig(ensemble_size=64, pause_hold=True))):
        assert filt._pause is not None
        n = int(1.0 / v0 * RATE)
        for k in range(n):
            filt.assimilate(_hand(stroke, k / (n - 1)), 0.0 if k == 0 else 1.0 / RATE)
            assert not filt.paused


def test_the_filters_own_corrections_are_not_the_partners_pace():
    """A lagging filter whose update moves the phase on (catching up with a fast partner) has
    not seen a still hand; the same advance by prediction is a pause."""
    w = PauseWatch(_regions())
    w.observe(0.0, np.array([2.0]), 0.2, _far_end)
    w.updated(0.35)                                          # the update moved it 0.15
    assert w.observe(0.03, np.array([2.0]), 0.351, _far_end) == 0.0 and not w.paused
    w.updated(0.351)
    assert w.observe(0.2, np.array([2.0]), 0.5, _far_end) == 0.0 and w.paused  # predicted


def test_a_stop_from_the_filters_pace_is_a_pause():
    """The hand's last move went as the prior at the filter's phases has it (1.2 against
    1.2): the still hand that follows is a stop in the reach."""
    w = PauseWatch(_regions())
    w.observe(0.0, np.array([2.0]), 0.2, _far_end)
    w.observe(0.1, np.array([3.2]), 0.32, _far_end)          # moved 1.2, the prior 1.2
    assert w.at_pace()
    assert w.observe(0.2, np.array([3.2]), 0.45, _far_end) == 0.0 and w.paused


def test_a_hand_already_slower_than_the_filters_pace_is_no_pause():
    """A hand that moved 1.2 while the prior at the filter's phases moved 3 (squared
    difference 3.24 against the still test's 1) was already slowing, an arrival or a partner
    slower than the filter: still after it, it is not held as a pause."""
    w = PauseWatch(_regions())
    w.observe(0.0, np.array([2.0]), 0.2, _far_end)
    w.observe(0.3, np.array([3.2]), 0.5, _far_end)
    assert not w.at_pace()
    for k in range(1, 4):
        w.observe(0.3 + 0.1 * k, np.array([3.2]), 0.5 + 0.1 * k, _far_end)
        assert not w.paused
    w.observe(0.8, np.array([4.4]), 0.62, _far_end)         # moved again at pace (1.2, 1.2)
    assert w.at_pace()
    w.observe(0.9, np.array([4.4]), 0.75, _far_end)
    assert w.paused


def test_no_pause_before_the_onset_phase():
    w = PauseWatch(RestRegions(StillnessTest(np.ones(1), 1.0), 0.4, 0.8,
                               np.linspace(0.0, 10.0, GRID)[:, None], np.ones(1)))
    w.observe(0.0, np.array([2.0]), 0.2, _far_end)
    w.observe(0.2, np.array([2.0]), 0.35, _far_end)     # the prior moved 1.5, but before 0.4
    assert not w.paused


def test_no_pause_where_the_phase_band_reaches_the_end_rest():
    """At phase 0.35 with rest_phase 0.4, a phase std of 0.03 (band 0.35 + 1.96 x 0.03 =
    0.41) may already be in the end rest: the end rule's, no pause; 0.01 is not."""
    for std, paused in ((0.03, False), (0.01, True)):
        w = PauseWatch(_regions(rest_phase=0.4))
        w.observe(0.0, np.array([2.0]), 0.2, _far_end, phase_std=std)
        w.observe(0.2, np.array([2.0]), 0.35, _far_end, phase_std=std)
        assert w.paused is paused
