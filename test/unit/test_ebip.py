"""eBIP (bip_ros.core.ebip) against the EKF on a linear-Gaussian case, its seeding, its
interface, and the make_filter factory. No wall-clock assertions (bench/filter_speed.py times it)."""
import dataclasses
import inspect

import numpy as np
import pytest

from bip_ros.core.ebip import EnsembleBipFilter, EnsembleConfig
from bip_ros.core.evaluation import evaluate_sequence
from bip_ros.core.filter import BipFilter
from bip_ros.core.filter_config import FilterConfig
from bip_ros.core.filters import KINDS, filter_config, filter_kind, make_filter
from bip_ros.core.model import BipModel
from bip_ros.core.synthetic import make_demos, sample_demo

RATE = 30.0
N_STEPS = 60


@pytest.fixture(scope='module')
def synthetic():
    demos, M, _ = make_demos(n_demos=60, n_obs=2, n_ctl=3, seed=3)
    model = BipModel.train(demos, slice(0, 2), n_basis=10, sample_rate_hz=RATE)
    y, _ = sample_demo(100, np.array([1.3, 0.7]), M, np.random.default_rng(11))
    return model, M, y


def linear_model(model):
    """Phase and phase velocity known (prior variance ~0) and no process noise: the
    observation model is then linear in the weights and the EKF is the exact Kalman filter."""
    return dataclasses.replace(model, phase_var=1e-14, phase_velocity_var=1e-14)


LINEAR = dict(phase_accel_noise=0.0, initial_phase=0.1)


def replay(filters, y, n=N_STEPS):
    for k in range(n):
        for f in filters:
            f.assimilate(y[k, :2], 0.0 if k == 0 else 1.0 / RATE)


def weights_exact_prior(model, filt):
    """The filter's members with their weights whitened: sample mean and covariance equal
    the prior exactly, phase and phase velocity at the prior mean."""
    X = filt.members
    E = X.shape[0]
    W = X[:, 2:] - X[:, 2:].mean(axis=0)
    W = np.linalg.solve(np.linalg.cholesky(W.T @ W / (E - 1)), W.T).T
    X[:, 2:] = W @ np.linalg.cholesky(model.cov_w).T + model.mean_w
    X[:, 0], X[:, 1] = LINEAR['initial_phase'], model.phase_velocity_mean
    return X


# ---------------------------------------------------------------- linear-Gaussian agreement
def test_square_root_update_is_the_kalman_update_for_an_exact_prior_ensemble(synthetic):
    """Algebra check: an ensemble carrying the prior's mean and covariance exactly gives the
    Kalman posterior to round-off after 60 updates (the ETKF transform is exact, not sampled)."""
    model, _, y = synthetic
    lin = linear_model(model)
    ekf = make_filter(lin, 'ekf', full_covariance=True, **LINEAR)
    en = make_filter(lin, 'ebip', ensemble_size=200, seed=1, **LINEAR)
    en.set_members(weights_exact_prior(lin, en))
    replay([ekf, en], y)
    P = ekf.covariance()
    assert np.max(np.abs(en.mean() - ekf.mean())) < 1e-8
    assert np.max(np.abs(en.covariance()[2:, 2:] - P[2:, 2:])) < 1e-9 * np.max(np.abs(P))


@pytest.mark.parametrize('form', ['sqrt', 'perturbed'])
def test_log_likelihood_is_the_kalman_one_for_an_exact_prior_ensemble(synthetic, form):
    """The ensemble's predictive log-likelihood, log N(z; mean h, S) with S the members'
    predicted-observation spread plus the noise, is the EKF's at every update when the
    ensemble carries the prior exactly (linear-Gaussian case); 0.0 before the first and after
    a reset. The perturbed form's members are not exact after its first update: only that
    one is compared."""
    model, _, y = synthetic
    lin = linear_model(model)
    ekf = make_filter(lin, 'ekf', **LINEAR)
    en = make_filter(lin, 'ebip', ensemble_size=200, seed=1, form=form, **LINEAR)
    en.set_members(weights_exact_prior(lin, en))
    assert en.last_log_likelihood == 0.0 and type(en.last_log_likelihood) is float
    got = []
    for k in range(20 if form == 'sqrt' else 1):
        for f in (ekf, en):
            f.assimilate(y[k, :2], 0.0 if k == 0 else 1.0 / RATE)
        assert en.last_log_likelihood == pytest.approx(ekf.last_log_likelihood, abs=1e-7)
        got.append(en.last_log_likelihood)
    assert len(set(got)) == len(got)
    en.reset()
    assert en.last_log_likelihood == 0.0


@pytest.mark.parametrize('form', ['sqrt', 'perturbed'])
def test_large_ensemble_agrees_with_ekf_within_sampling_error(synthetic, form):
    """E = 2000 members drawn from the prior: posterior mean within half a posterior std of
    the EKF (rms over weights; sampling error ~ 10 / sqrt(E) std here), posterior std and the
    roll-out's std within 10 %."""
    model, _, y = synthetic
    lin = linear_model(model)
    ekf = make_filter(lin, 'ekf', full_covariance=True, **LINEAR)
    en = make_filter(lin, 'ebip', ensemble_size=2000, seed=4, form=form, **LINEAR)
    replay([ekf, en], y)
    sd = np.sqrt(np.diag(ekf.covariance()))[2:]
    err = (en.mean() - ekf.mean())[2:] / sd
    assert np.sqrt(np.mean(err ** 2)) < 0.5
    ratio = np.sqrt(np.diag(en.covariance()))[2:] / sd
    assert 0.9 < ratio.min() and ratio.max() < 1.1
    r_ekf, r_en = ekf.rollout(n_samples=20, with_std=True), en.rollout(n_samples=20, with_std=True)
    np.testing.assert_allclose(r_en.controlled_std, r_ekf.controlled_std, rtol=0.1)
    assert np.max(np.abs(r_en.controlled - r_ekf.controlled)) < 0.5 * r_ekf.controlled_std.max()
    assert abs(en.phase - ekf.phase) < 1e-6


def test_ensemble_mean_is_unbiased_across_seeds(synthetic):
    """Over 8 seeds (E = 500) the average posterior mean is the EKF's to within its standard
    error: the ensemble error is sampling noise, not a bias of the update."""
    model, _, y = synthetic
    lin = linear_model(model)
    ekf = make_filter(lin, 'ekf', **LINEAR)
    runs = []
    for seed in range(8):
        en = make_filter(lin, 'ebip', ensemble_size=500, seed=seed, **LINEAR)
        replay([en], y, 40)
        runs.append(en.mean()[2:])
    replay([ekf], y, 40)
    runs = np.array(runs)
    se = runs.std(axis=0, ddof=1) / np.sqrt(len(runs))
    z = (runs.mean(axis=0) - ekf.mean()[2:]) / se
    assert np.sqrt(np.mean(z ** 2)) < 1.6           # t(7) statistics: rms ~1.2
    assert np.max(np.abs(z)) < 6.0


# ---------------------------------------------------------------- seeding
def test_deterministic_under_a_seed_and_reset_restores_the_prior(synthetic):
    model, _, y = synthetic
    a, b = (make_filter(model, 'ebip', ensemble_size=64, seed=7) for _ in range(2))
    c = make_filter(model, 'ebip', ensemble_size=64, seed=8)
    replay([a, b, c], y, 40)
    assert a.phase == b.phase and a.phase_velocity_std == b.phase_velocity_std
    np.testing.assert_array_equal(a.rollout(n_samples=30).controlled,
                                  b.rollout(n_samples=30).controlled)
    assert c.phase != a.phase
    first = a.phase
    a.reset()
    fresh = make_filter(model, 'ebip', ensemble_size=64, seed=7)
    np.testing.assert_array_equal(a.members, fresh.members)
    replay([a], y, 40)
    assert a.phase == first


def test_prior_ensemble_is_centred_on_the_prior(synthetic):
    model, _, _ = synthetic
    f = make_filter(model, 'ebip', ensemble_size=300, seed=0, initial_phase=0.5)
    np.testing.assert_allclose(f.mean()[2:], model.mean_w, atol=1e-12)
    assert abs(f.phase_velocity - model.phase_velocity_mean) < 4 * np.sqrt(
        model.phase_velocity_var / 300)
    assert f.phase_std == pytest.approx(np.sqrt(model.phase_var), rel=0.25)


def test_demonstration_weights_seed_the_members(synthetic):
    model, _, _ = synthetic
    W = model.mean_w + np.random.default_rng(0).standard_normal((5, model.n_weights)) * 0.1
    f = EnsembleBipFilter(model, EnsembleConfig(ensemble_size=40, seed=2), demo_weights=W)
    rows = f.members[:, 2:]
    assert all(np.min(np.abs(W - r).max(axis=1)) < 1e-12 for r in rows)
    g = EnsembleBipFilter(model, EnsembleConfig(ensemble_size=40, seed=2, jitter=0.1),
                          demo_weights=W)
    assert not np.allclose(g.members[:, 2:], rows)
    with pytest.raises(ValueError):
        EnsembleBipFilter(model, EnsembleConfig(ensemble_size=4), demo_weights=W[:, :3])


# ---------------------------------------------------------------- interface
@pytest.mark.parametrize('kind', ['ekf', 'ebip'])
def test_observed_rollout_read_late_is_the_one_at_the_rollout(synthetic, kind):
    """Both filters compute the observed roll-out when it is first read: read after more
    updates, it is still the prediction of the roll-out's time (and the hand at the current
    phase, ``state_at_phase``, is its first row)."""
    model, _, y = synthetic
    f = make_filter(model, kind, **({'ensemble_size': 32} if kind == 'ebip' else {}))
    replay([f], y, 20)
    late, now = f.rollout(n_samples=9), f.rollout(n_samples=9)
    want = now.observed.copy()
    np.testing.assert_allclose(f.state_at_phase()[1], want[0], rtol=1e-12)
    for k in range(20, 30):
        f.assimilate(y[k, :2], 1.0 / RATE)
    assert not np.allclose(f.rollout(n_samples=9).observed, want)
    np.testing.assert_array_equal(late.observed, want)


def _public(cls):
    return {n for n, _ in inspect.getmembers(cls) if not n.startswith('_')}


def test_same_public_interface_and_shapes_as_bip_filter(synthetic):
    model, _, y = synthetic
    assert _public(BipFilter) <= _public(EnsembleBipFilter)
    for name in ('rollout', 'assimilate', 'predict', 'update', 'reset'):
        assert (list(inspect.signature(getattr(BipFilter, name)).parameters)
                == list(inspect.signature(getattr(EnsembleBipFilter, name)).parameters)), name
    ekf, en = make_filter(model, 'ekf'), make_filter(model, 'ebip', ensemble_size=32)
    replay([ekf, en], y, 30)
    for kw in (dict(n_samples=25), dict(n_samples=1), dict(time_step=0.1),
               dict(time_step=0.1, lookahead_s=0.3, with_std=True)):
        r1, r2 = ekf.rollout(**kw), en.rollout(**kw)
        for field in ('phases', 'times', 'controlled', 'observed'):
            assert getattr(r1, field).shape == getattr(r2, field).shape, (kw, field)
        assert (r1.controlled_std is None) == (r2.controlled_std is None)
    c1, o1 = ekf.state_at_phase()
    c2, o2 = en.state_at_phase()
    assert c1.shape == c2.shape and o1.shape == o2.shape
    assert en.mean().shape == ekf.mean().shape == (model.state_dim,)
    for v in (en.phase, en.phase_velocity, en.phase_std, en.phase_velocity_std):
        assert isinstance(v, float) and np.isfinite(v)
    assert en.n_updates == 30 and en.time == pytest.approx(29 / RATE)
    with pytest.raises(ValueError):
        en.update(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError):
        en.update(np.zeros(3))
    with pytest.raises(ValueError):
        en.predict(-1.0)
    with pytest.raises(ValueError):
        en.rollout()


def test_ebip_follows_the_phase_on_synthetic_demonstrations(synthetic):
    """Phase unknown (the nonlinear case): eBIP tracks a demonstration like the EKF does."""
    model, _, y = synthetic
    a, _ = evaluate_sequence(model, y, kind='ekf')
    b, _ = evaluate_sequence(model, y, kind='ebip', config=filter_config('ebip', ensemble_size=128))
    assert b['phase_error_end'] < 0.06
    for key in ('rmse_25', 'rmse_50', 'rmse_75'):
        assert b[key] < 1.5 * a[key] + 0.02, key


def test_clipping_keeps_every_member_in_range(synthetic):
    model, _, y = synthetic
    f = make_filter(model, 'ebip', ensemble_size=64, phase_accel_noise=1.0)
    for k in range(40):
        f.assimilate(y[0, :2], 1.0 / RATE)          # a still partner
    X = f.members
    assert X[:, 0].min() >= 0.0 and X[:, 0].max() <= 1.0 and X[:, 1].min() >= 0.0


# ---------------------------------------------------------------- factory
def test_make_filter_kinds_configs_and_errors(synthetic):
    model, _, _ = synthetic
    assert KINDS == ('ekf', 'ebip')
    assert isinstance(make_filter(model), BipFilter)
    f = make_filter(model, 'ebip', FilterConfig(phase_accel_noise=0.02), ensemble_size=16, seed=3)
    assert isinstance(f, EnsembleBipFilter) and filter_kind(f) == 'ebip'
    assert f.config.phase_accel_noise == 0.02 and f.ensemble_size == 16 and f.config.seed == 3
    g = make_filter(model, 'ekf', EnsembleConfig(measurement_noise_scale=2.0))
    assert filter_kind(g) == 'ekf' and g.config.measurement_noise_scale == 2.0
    with pytest.raises(ValueError, match='filter kind'):
        make_filter(model, 'ukf')
    with pytest.raises(ValueError, match='ensemble_size'):
        make_filter(model, 'ekf', ensemble_size=10)
    with pytest.raises(ValueError):
        make_filter(model, 'ebip', ensemble_size=1)
    with pytest.raises(ValueError):
        make_filter(model, 'ebip', form='magic')


def test_cli_train_records_the_filter_and_evaluate_uses_it(tmp_path):
    import json

    from bip_ros.cli import main
    from bip_ros.core.synthetic import write_csv_set
    write_csv_set(tmp_path / 'csv', n_train=12, n_test=2, seed=5)
    model_path = tmp_path / 'model'
    assert main(['train', str(tmp_path / 'csv' / 'train'), '--observed-columns', '0:2',
                 '--n-basis', '6', '--filter', 'ebip', '--out', str(model_path), '--quiet']) == 0
    assert BipModel.load(model_path).info['filter'] == 'ebip'
    for extra, kind in (([], 'ebip'), (['--filter', 'ekf'], 'ekf')):
        out = tmp_path / f'{kind}.json'
        assert main(['evaluate', '--model', str(model_path), str(tmp_path / 'csv' / 'test'),
                     '--json', str(out), '--quiet'] + extra) == 0
        report = json.loads(out.read_text())
        assert report['filter'] == kind and np.isfinite(report['aggregate']['rmse_50'])


@pytest.mark.parametrize('field, value, message', [
    ('phase_accel_noise', float('inf'), 'ensemble config phase_accel_noise must be finite'),
    ('jitter', -0.1, 'ensemble config jitter must be a finite number >= 0, got -0.1'),
    ('min_phase_velocity', float('nan'), 'ensemble config min_phase_velocity must be a finite'),
    ('measurement_noise_scale', 0.0, 'ensemble config measurement_noise_scale must be > 0'),
    ('initial_phase', 1.5, 'ensemble config initial_phase must lie in [0, 1], got 1.5'),
    ('max_rollout_samples', 1, 'ensemble config max_rollout_samples must be >= 2'),
    ('ensemble_size', 1, 'ensemble_size must be >= 2, got 1')])
def test_ensemble_config_refuses_bad_values_by_name(field, value, message):
    """The checks both configs share (filter_config.check_shared_fields) name this one."""
    with pytest.raises(ValueError) as exc:
        EnsembleConfig(**{field: value}).validate()
    assert message in str(exc.value)
    EnsembleConfig().validate()
