"""The partner's tempo from their own reach (``bip_ros.core.tempo.OnsetTempo``, issue 11
claim 2): the time from the motion onset to the prior's mid-reach distance gives the phase
velocity, and ``BipFilter`` raises its phase velocity to it."""

import numpy as np
import pytest

from bip_ros.core.ebip import EnsembleBipFilter, EnsembleConfig
from bip_ros.core.filter import BipFilter
from bip_ros.core.filter_config import FilterConfig
from bip_ros.core.model import BipModel
from bip_ros.core.stillness import GRID, HeldSamples, RestRegions, StillnessTest
from bip_ros.core.tempo import OnsetTempo, tempo_levels

RATE = 30.0
REACH = (0.2, 0.5)                     # the prior's reach, phases


def _min_jerk(s):
    s = np.clip(s, 0.0, 1.0)
    return 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5


def _regions(amplitude=10.0):
    """A 1-D prior hand, still before and after a min-jerk reach over REACH; threshold 1 on
    the squared distance (inv_var 1)."""
    ph = np.linspace(0.0, 1.0, GRID)
    hand = amplitude * _min_jerk((ph - REACH[0]) / (REACH[1] - REACH[0]))[:, None]
    return RestRegions(StillnessTest(np.ones(1), 1.0), REACH[0], REACH[1], hand, np.ones(1))


def _estimate(rest, duration, amplitude=10.0, wait=0.5):
    """The tempo OnsetTempo measures for a partner who waits ``wait`` s, then reaches the
    prior's shape in ``duration`` s."""
    levels = tempo_levels(rest)
    held = HeldSamples(rest.test)
    tempo = None
    for k in range(int(RATE * (wait + duration))):
        t = k / RATE
        y = np.array([amplitude * _min_jerk((t - wait) / duration)])
        if tempo is None:
            if held.moved(t, y):
                tempo = OnsetTempo.start(levels, rest.test.inv_var, held, t, y)
            continue
        v = tempo.observe(t, y)
        if v is not None:
            assert tempo.done
            return v
    return None


def test_levels_are_the_onset_and_the_fastest_point_of_the_prior_reach():
    lv = tempo_levels(_regions())
    assert lv.start_phase == pytest.approx(0.2 + 0.3 * 0.215, abs=0.01)   # min-jerk at 1 / 10
    assert lv.mid_phase == pytest.approx(0.35, abs=0.003)
    assert lv.mid2 == pytest.approx(25.0, rel=0.01)                       # half of 10, squared
    off = RestRegions(StillnessTest(np.ones(1), np.inf), 0.0, np.inf)
    assert tempo_levels(off) is None


@pytest.mark.parametrize('duration', [0.8, 1.6, 3.2])
def test_a_partner_with_the_prior_shape_gets_the_prior_phase_span_over_their_duration(duration):
    v = _estimate(_regions(), duration)
    assert v == pytest.approx((REACH[1] - REACH[0]) / duration, rel=0.04)


def test_amplitude_biases_the_estimate_the_way_the_filter_uses_it():
    # a shorter reach takes longer to the prior's mid distance: under-estimated (why the
    # filter only raises its velocity to the estimate); a partner who never gets there: none
    rest, ideal = _regions(), 0.3 / 1.6
    assert _estimate(rest, 1.6, amplitude=8.0) < ideal < _estimate(rest, 1.6, amplitude=12.0)
    assert _estimate(rest, 1.6, amplitude=4.0) is None


def _rest_demos(n=20, seed=0):
    """Hand (1 DoF) still, min-jerk reach over phases REACH, still; one controlled DoF."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        T = int(rng.uniform(270, 330))
        ph = np.linspace(0.0, 1.0, T)
        a = rng.normal(1.0, 0.1)
        hand = a * _min_jerk((ph - REACH[0]) / (REACH[1] - REACH[0]))
        ctl = 2.0 * a * _min_jerk((ph - 0.3) / 0.4)
        out.append(np.stack([hand, ctl], axis=1) + rng.normal(0, 0.02, (T, 2)))
    return out


@pytest.fixture(scope='module')
def model():
    return BipModel.train(_rest_demos(), slice(0, 1), n_basis=12, sample_rate_hz=RATE)


def _run(model, duration, onset_tempo, wait=1.0, which='ekf', renoise=False):
    """Phase velocities of a filter over a partner's reach of ``duration`` s, and the sample
    at which the tempo was measured (None: never); ``renoise``: the EKF is given its own
    noise again first (``set_noise``)."""
    f = (BipFilter(model, FilterConfig(onset_tempo=onset_tempo)) if which == 'ekf' else
         EnsembleBipFilter(model, EnsembleConfig(onset_tempo=onset_tempo, ensemble_size=64)))
    if renoise:
        f.set_noise(f.phase_accel_noise, f.config.measurement_noise_scale)
    vs, at, measuring = [], None, False
    for k in range(int(RATE * (wait + duration))):
        t = k / RATE
        f.assimilate(np.array([_min_jerk((t - wait) / duration)]), 0.0 if k == 0 else 1 / RATE)
        vs.append(f.phase_velocity)
        measuring = measuring or f._tempo is not None
        if measuring and f._tempo is None and at is None:
            at = k
    return np.array(vs), at


@pytest.mark.parametrize('which', ['ekf', 'ebip'])
def test_filter_raises_its_velocity_for_a_fast_partner_and_keeps_it_for_a_slow_one(model, which):
    v0 = model.phase_velocity_mean
    prior_duration = (REACH[1] - REACH[0]) / v0       # the prior's reach at its mean pace
    on, at = _run(model, 0.4 * prior_duration, True, which=which)
    off, at_off = _run(model, 0.4 * prior_duration, False, which=which)
    assert at is not None and at_off is None          # measured once, then dropped
    ideal = v0 / 0.4
    assert on[at] == pytest.approx(ideal, rel=0.25)
    if which == 'ekf':        # the EKF lags the fast partner: the tempo replaces its velocity
        assert abs(on[at] - ideal) < 0.5 * abs(off[at] - ideal)
        assert on[-1] > off[-1]
    else:                     # eBIP already follows within the estimate's 95 % interval: kept
        np.testing.assert_allclose(on, off, rtol=0, atol=1e-12)
    # a slow partner: the estimate is below the filter's velocity, which is kept
    slow_on, at = _run(model, 2.0 * prior_duration, True, which=which)
    slow_off, _ = _run(model, 2.0 * prior_duration, False, which=which)
    assert at is not None
    np.testing.assert_allclose(slow_on, slow_off, rtol=0, atol=1e-12)


@pytest.mark.parametrize('onset_tempo', [True, False])
def test_set_noise_keeps_the_onset_tempo_as_configured(model, onset_tempo):
    """A filter given its noise again (``set_noise``: the state and the rules rebuilt) runs a
    fast partner exactly as a fresh one: the tempo still measured when on, still not when
    off."""
    duration = 0.4 * (REACH[1] - REACH[0]) / model.phase_velocity_mean
    fresh, at = _run(model, duration, onset_tempo)
    again, at_again = _run(model, duration, onset_tempo, renoise=True)
    assert (at is not None) is onset_tempo and at_again == at
    np.testing.assert_array_equal(again, fresh)


def test_onset_tempo_is_on_by_default_and_needs_the_still_hand_rules(model):
    assert FilterConfig().onset_tempo and EnsembleConfig().onset_tempo
    assert BipFilter(model, FilterConfig(stillness_false_alarm=0.0))._tempo_levels is None
