"""Behaviour of the structured BIP filter, against a dense reference and on synthetic data."""
import numpy as np
import pytest

from bip_ros.core.filter import BipFilter
from bip_ros.core.filter_config import FilterConfig
from bip_ros.core.model import BipModel

from dense_ekf import DenseEkf
from bip_ros.core.synthetic import make_demos, sample_demo

RATE = 30.0
# the paper's filter (constant-velocity phase model everywhere): no still-hand rules
# (bip_ros.core.stillness; their behaviour is tested in test_temporal.py)
PAPER = {'stillness_false_alarm': 0.0}


@pytest.fixture(scope='module')
def synthetic():
    demos, M, _ = make_demos(n_demos=60, n_obs=2, n_ctl=3, seed=3)
    model = BipModel.train(demos, slice(0, 2), n_basis=10, sample_rate_hz=RATE)
    return model, M


def run(filt, y, rate=RATE):
    for k in range(y.shape[0]):
        filt.assimilate(y[k], 0.0 if k == 0 else 1.0 / rate)


@pytest.mark.parametrize('joseph', [False, True])
def test_fast_filter_matches_dense_reference_over_a_whole_interaction(synthetic, joseph):
    model, M = synthetic
    cfg = FilterConfig(full_covariance=True, joseph=joseph, pending_limit=7, **PAPER)
    fast, dense = BipFilter(model, cfg), DenseEkf(model, cfg)
    y, _ = sample_demo(110, np.array([1.3, 0.7]), M, np.random.default_rng(11))
    for k in range(y.shape[0]):
        dt = 0.0 if k == 0 else 1.0 / RATE
        fast.assimilate(y[k, :2], dt)
        dense.predict(dt)
        dense.update(y[k, :2])
        if k % 10 == 0 or k == y.shape[0] - 1:
            mu, P = fast.mean(), fast.covariance()
            assert np.max(np.abs(mu - dense.mu)) <= 1e-9 * np.max(np.abs(dense.mu))
            assert np.max(np.abs(P - dense.P)) <= 1e-9 * np.max(np.abs(dense.P))


def test_rollout_std_matches_dense_covariance(synthetic):
    model, M = synthetic
    cfg = FilterConfig(full_covariance=True)
    fast, dense = BipFilter(model, cfg), DenseEkf(model, cfg)
    y, _ = sample_demo(90, np.array([0.8, 1.1]), M, np.random.default_rng(2))
    for k in range(40):
        dt = 0.0 if k == 0 else 1.0 / RATE
        fast.assimilate(y[k, :2], dt)
        dense.predict(dt)
        dense.update(y[k, :2])
    r = fast.rollout(n_samples=25, with_std=True)
    slices = model.weight_slices()
    for j, d in enumerate(model.controlled_idx):
        sl = slices[d]
        Phi = model.bases[d].values(r.phases)
        Pdd = dense.P[2 + sl.start:2 + sl.stop, 2 + sl.start:2 + sl.stop]
        std = np.sqrt(np.einsum('nb,bc,nc->n', Phi, Pdd, Phi)) * model.scale[d]
        np.testing.assert_allclose(r.controlled_std[:, j], std, rtol=1e-9)


def test_known_phase_conditioning_recovers_the_controlled_trajectory(synthetic):
    model, M = synthetic
    T = 100
    a = np.array([1.4, 0.6])           # away from the prior mean amplitude of 1
    y, _ = sample_demo(T, a, M, np.random.default_rng(4), noise=0.0)
    # Known phase: tiny phase uncertainty, true phase velocity, no process noise.
    filt = BipFilter(model, FilterConfig(phase_accel_noise=0.0, **PAPER))
    filt.reset(phase_velocity=RATE / (T - 1))
    filt._P_aa[:2, :2] = np.diag([1e-12, 1e-12])
    for k in range(T // 2):
        filt.assimilate(y[k, :2], 0.0 if k == 0 else 1.0 / RATE)
    assert abs(filt.phase - (T // 2 - 1) / (T - 1)) < 1e-6
    r = filt.rollout(n_samples=T - T // 2 + 1)
    truth = y[T // 2 - 1:, 2:]
    prior = model.mean_trajectory(T)[T // 2 - 1:, 2:]
    err = np.sqrt(np.mean((r.controlled - truth) ** 2))
    err_prior = np.sqrt(np.mean((prior - truth) ** 2))
    assert err < 0.1 * np.sqrt(np.mean(truth ** 2))
    assert err < 0.25 * err_prior


@pytest.mark.parametrize('speed', [0.75, 1.0, 1.33])
def test_phase_tracks_truth_at_different_speeds(synthetic, speed):
    model, M = synthetic
    T = int(round(100 * speed))
    y, _ = sample_demo(T, np.array([1.1, 0.9]), M, np.random.default_rng(7))
    filt = BipFilter(model, FilterConfig(**PAPER))
    errors = []
    for k in range(T):
        filt.assimilate(y[k, :2], 0.0 if k == 0 else 1.0 / RATE)
        if k >= T // 4:
            errors.append(abs(filt.phase - k / (T - 1)))
    # Tolerance: after the first quarter the estimate stays within 0.15 of the true phase and
    # ends within 0.05.
    assert max(errors) < 0.15
    assert errors[-1] < 0.05


def test_partner_who_never_moves_stops_the_phase(synthetic):
    model, M = synthetic
    y0, _ = sample_demo(100, np.array([1.0, 1.0]), M, np.random.default_rng(0), noise=0.0)
    still = np.repeat(y0[:1, :2], 150, axis=0) + 0.005 * np.random.default_rng(1).normal(size=(150, 2))
    filt = BipFilter(model)
    start = filt.rollout(n_samples=2).controlled[0]
    run(filt, still)
    assert filt.phase_velocity < 0.1 * model.phase_velocity_mean
    assert filt.phase < 0.15
    c_now, _ = filt.state_at_phase()
    spread = np.ptp(model.mean_trajectory(50)[:, 2:], axis=0)
    assert np.all(np.abs(c_now - start) < 0.2 * spread)


def test_pause_before_moving_is_recovered_from(synthetic):
    model, M = synthetic
    T = 100
    y, _ = sample_demo(T, np.array([1.2, 0.9]), M, np.random.default_rng(5))
    pause = np.repeat(y[:1, :2], 90, axis=0)          # 3 s holding still
    filt = BipFilter(model)
    run(filt, np.concatenate([pause, y[:, :2]]))
    assert abs(filt.phase - 1.0) < 0.08


def test_covariance_stays_symmetric_positive_definite_over_10000_updates(synthetic):
    model, M = synthetic
    filt = BipFilter(model, FilterConfig(full_covariance=True))
    rng = np.random.default_rng(9)
    y, _ = sample_demo(100, np.array([1.0, 1.0]), M, rng)
    for k in range(10000):
        if k % 100 == 0:
            filt.reset()
            y, _ = sample_demo(100, rng.normal(1.0, 0.3, 2), M, rng)
        filt.assimilate(y[k % 100, :2], 1.0 / RATE)
        if k % 997 == 0:
            P = filt.covariance()
            Paa = filt._P_aa
            assert np.allclose(Paa, Paa.T, rtol=0, atol=1e-13 * np.max(np.abs(Paa)))
            np.linalg.cholesky(P)
            assert np.allclose(P, P.T, rtol=0, atol=1e-12 * np.max(np.abs(P)))
    np.linalg.cholesky(filt.covariance())


def test_bad_observations_are_refused_and_leave_the_state_untouched(synthetic):
    model, _ = synthetic
    filt = BipFilter(model)
    before = filt.mean().copy()
    with pytest.raises(ValueError, match='NaN'):
        filt.update(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match='expected 2'):
        filt.update(np.zeros(3))
    with pytest.raises(ValueError, match='dt'):
        filt.predict(-1.0)
    np.testing.assert_array_equal(filt.mean(), before)


def test_rollout_by_time_step_maps_phase_to_time(synthetic):
    model, _ = synthetic
    filt = BipFilter(model, FilterConfig(**PAPER))     # not waiting for the hand to move
    r = filt.rollout(time_step=0.1)
    assert r.phases[0] == 0.0 and r.phases[-1] == pytest.approx(1.0)
    np.testing.assert_allclose(np.diff(r.times), 0.1)
    # phase velocity ~ 1/duration: reaching phase 1 takes about 1/phase_velocity seconds
    assert r.times[-1] == pytest.approx(1.0 / filt.phase_velocity, abs=0.11)
    la = filt.rollout(n_samples=10, lookahead_s=0.5)
    assert la.phases[0] == pytest.approx(0.5 * filt.phase_velocity)


def test_pending_low_rank_terms_stay_bounded(synthetic):
    model, M = synthetic
    filt = BipFilter(model, FilterConfig(pending_limit=16))
    y, _ = sample_demo(100, np.array([1.0, 1.0]), M)
    run(filt, y[:, :2])
    assert filt._pending_cols < 16
