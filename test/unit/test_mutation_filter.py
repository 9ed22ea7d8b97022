"""BipFilter behaviours that mutation testing found unchecked (docs/MUTATION.md): one each."""
import dataclasses
import re

import numpy as np
import pytest

from bip_ros.core.basis import GaussianBasis
from bip_ros.core.filter import BipFilter
from bip_ros.core.filter_config import FilterConfig, process_noise
from bip_ros.core.model import BipModel
from bip_ros.core.synthetic import make_demos, sample_demo

from dense_ekf import DenseEkf, basis_row, white_acceleration_noise

RATE = 30.0


@pytest.fixture(scope='module')
def demos():
    return make_demos(n_demos=30, n_obs=2, n_ctl=3, seed=5)


@pytest.fixture(scope='module')
def model(demos):
    return BipModel.train(demos[0], slice(0, 2), n_basis=8, sample_rate_hz=RATE)


def feed(fast, dense, y, n):
    for k in range(n):
        dt = 0.0 if k == 0 else 1.0 / RATE
        fast.assimilate(y[k, :2], dt)
        if dense is not None:
            dense.predict(dt)
            dense.update(y[k, :2])


def dense_curve(model, mu, d, phases):
    """DoF ``d`` in data units at ``phases`` from a dense state mean (reference basis)."""
    start = sum(model.bases[j].n_basis for j in range(d))
    b = model.bases[d]
    w = mu[2 + start:2 + start + b.n_basis]
    rows = np.array([basis_row(p, b.n_basis, b.width)[0] for p in phases])
    return model.offset[d] + model.scale[d] * (rows @ w)


@pytest.mark.parametrize('dt', [0.002, 1.0 / 30, 0.4, 2.5])
@pytest.mark.parametrize('q', [1e-3, 0.7])
def test_process_noise_is_the_white_acceleration_integral(dt, q):
    np.testing.assert_allclose(process_noise(dt, q), white_acceleration_noise(dt, q), rtol=1e-12)


@pytest.mark.parametrize('n_basis', [[6, 6, 8, 10, 8], [6, 7, 8, 8, 8], [8, 7, 8, 8, 9]],
                         ids=['ctl-groups', 'obs-groups', 'shared-basis'])
def test_rollout_with_per_dof_bases_matches_the_dense_reference(demos, n_basis):
    model = BipModel.train(demos[0], slice(0, 2), n_basis=n_basis, sample_rate_hz=RATE)
    cfg = FilterConfig(full_covariance=True)
    fast, dense = BipFilter(model, cfg), DenseEkf(model, cfg)
    y, _ = sample_demo(90, np.array([1.2, 0.8]), demos[1], np.random.default_rng(3))
    feed(fast, dense, y, 30)
    r = fast.rollout(n_samples=9, with_std=True)
    for j, d in enumerate(model.controlled_idx):
        np.testing.assert_allclose(r.controlled[:, j], dense_curve(model, dense.mu, d, r.phases),
                                   rtol=1e-9, atol=1e-9)
    for j, d in enumerate(model.observed_idx):
        np.testing.assert_allclose(r.observed[:, j], dense_curve(model, dense.mu, d, r.phases),
                                   rtol=1e-9, atol=1e-9)
    c_now, o_now = fast.state_at_phase()
    np.testing.assert_allclose(c_now, r.controlled[0], rtol=1e-12)
    np.testing.assert_allclose(o_now, r.observed[0], rtol=1e-12)


@pytest.mark.parametrize('n_basis', [[6, 6, 8, 10, 8], [6, 7, 8, 8, 8], [8, 8, 8, 8, 8]],
                         ids=['ctl-groups', 'obs-groups', 'one-basis'])
def test_observed_rollout_is_the_one_at_the_time_of_the_rollout(demos, n_basis):
    """The observed roll-out is computed when first read: it is the filter's prediction at
    the time of the roll-out (the dense reference then), not after later updates, and the
    same object on every read."""
    model = BipModel.train(demos[0], slice(0, 2), n_basis=n_basis, sample_rate_hz=RATE)
    cfg = FilterConfig(full_covariance=True)
    fast, dense = BipFilter(model, cfg), DenseEkf(model, cfg)
    y, _ = sample_demo(90, np.array([1.2, 0.8]), demos[1], np.random.default_rng(3))
    feed(fast, dense, y, 20)
    r = fast.rollout(n_samples=7)
    want = [dense_curve(model, dense.mu, d, r.phases) for d in model.observed_idx]
    for k in range(20, 30):                     # the weights move on
        fast.assimilate(y[k, :2], 1.0 / RATE)
    assert not np.allclose(fast.rollout(n_samples=7).observed, np.column_stack(want))
    for j in range(model.observed_idx.size):
        np.testing.assert_allclose(r.observed[:, j], want[j], rtol=1e-9, atol=1e-9)
    assert r.observed is r.observed
    moved = r.replace(controlled=r.controlled + 1.0)
    np.testing.assert_array_equal(moved.observed, r.observed)
    np.testing.assert_array_equal(moved.controlled, r.controlled + 1.0)
    with pytest.raises(TypeError, match='no field'):
        r.replace(speed=1.0)


def test_rollout_repr_says_its_size_and_phase_span():
    from bip_ros.core.rollout import Rollout
    r = Rollout(np.array([0.25, 0.5, 1.0]), np.zeros(3), np.zeros((3, 4)), None,
                lambda: np.zeros((3, 2)))
    assert repr(r) == 'Rollout(3 samples, phase 0.250..1.000, 4 controlled DoFs)'


def test_measurement_noise_scale_multiplies_the_model_noise(model, demos):
    cfg = FilterConfig(full_covariance=True, measurement_noise_scale=4.0)
    fast, dense = BipFilter(model, cfg), DenseEkf(model, cfg)
    y, _ = sample_demo(60, np.array([1.1, 0.9]), demos[1], np.random.default_rng(8))
    feed(fast, dense, y, 20)
    np.testing.assert_allclose(fast.mean(), dense.mu, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize('field, value, message', [
    ('phase_accel_noise', float('inf'), 'filter config phase_accel_noise must be finite, got inf'),
    ('min_phase_velocity', float('nan'),
     'filter config min_phase_velocity must be a finite number >= 0, got nan'),
    ('measurement_noise_scale', 0.0, 'filter config measurement_noise_scale must be > 0'),
    ('initial_phase', 1.5, 'filter config initial_phase must lie in [0, 1], got 1.5'),
    ('initial_phase', -0.1, 'filter config initial_phase must lie in [0, 1], got -0.1'),
    ('pending_limit', 0, 'filter config pending_limit must be >= 1'),
    ('max_rollout_samples', 1, 'filter config max_rollout_samples must be >= 2'),
])
def test_bad_filter_config_is_refused_naming_the_field(field, value, message):
    with pytest.raises(ValueError, match='^' + re.escape(message) + '$'):
        FilterConfig(**{field: value}).validate()


@pytest.mark.parametrize('field, value', [('initial_phase', 1.0), ('initial_phase', 0.0),
                                          ('pending_limit', 1), ('max_rollout_samples', 2)])
def test_filter_config_boundary_values_are_accepted(field, value):
    FilterConfig(**{field: value}).validate()


def test_covariance_needs_full_covariance(model):
    with pytest.raises(RuntimeError, match=r'^covariance\(\) needs FilterConfig\(full_covariance=True\)$'):
        BipFilter(model).covariance()


def test_time_and_update_count_start_at_zero_and_accumulate(model, demos):
    filt = BipFilter(model)
    filt.predict(0.25)
    filt.predict(0.5)
    assert filt.time == 0.75
    y, _ = sample_demo(40, np.array([1.0, 1.0]), demos[1], np.random.default_rng(1))
    for k in range(3):
        filt.update(y[k, :2])
    assert filt.n_updates == 3
    filt.reset()
    assert filt.time == 0.0 and filt.n_updates == 0


def test_predict_by_one_second_moves_the_phase_by_the_phase_velocity(model):
    filt = BipFilter(model)
    vel = filt.phase_velocity
    filt.predict(1.0)
    assert filt.phase == pytest.approx(min(vel, 1.0))
    assert filt.time == 1.0


@pytest.mark.parametrize('as_input', [list, tuple, lambda v: np.asarray(v, dtype=np.float32),
                                      lambda v: np.asarray(v)[None, :], lambda v: [list(v)]],
                         ids=['list', 'tuple', 'float32', '2-D array', '2-D list'])
def test_update_accepts_any_sequence_of_observed_values(model, demos, as_input):
    y, _ = sample_demo(40, np.array([1.0, 1.0]), demos[1], np.random.default_rng(2))
    ref, other = BipFilter(model), BipFilter(model)
    v = y[5, :2].astype(np.float32).astype(float)       # exactly representable in float32
    ref.update(v)
    other.update(as_input(v))
    np.testing.assert_array_equal(other.mean(), ref.mean())


def test_nan_observation_message():
    demos, _, _ = make_demos(n_demos=10, n_obs=1, n_ctl=1, seed=2)
    filt = BipFilter(BipModel.train(demos, [0], n_basis=5))
    with pytest.raises(ValueError, match='^observation contains NaN or inf$'):
        filt.update([float('inf')])


def test_negative_noise_that_skipped_validation_fails_with_a_clear_linalg_error(model):
    bad = dataclasses.replace(model, noise_var=-1e3 * np.ones(model.n_dof))
    filt = BipFilter(bad)
    with pytest.raises(np.linalg.LinAlgError, match='^innovation covariance is not positive definite$'):
        filt.update(model.mean_trajectory(2)[0, :2])


def test_pending_columns_are_counted_and_folded_at_the_limit(model, demos):
    filt = BipFilter(model, FilterConfig(pending_limit=8))
    y, _ = sample_demo(60, np.array([1.0, 1.0]), demos[1], np.random.default_rng(4))
    for k in range(30):
        filt.assimilate(y[k, :2], 1.0 / RATE)
        assert filt._pending_cols == 2 * (filt.n_updates % 4)    # 2 observed DoFs an update
        assert filt._pending_cols < 8
    filt.fold()
    assert filt._pending_cols == 0
    filt.assimilate(y[30, :2], 1.0 / RATE)
    filt.reset()
    assert filt._pending_cols == 0


def test_rollout_without_std_has_none(model):
    assert BipFilter(model).rollout(n_samples=5).controlled_std is None


@pytest.mark.parametrize('n', [1, 2, 5])
def test_rollout_by_samples_spaces_phases_evenly_from_start_to_one(model, n):
    filt = BipFilter(model, FilterConfig(initial_phase=0.2))
    r = filt.rollout(n_samples=n)
    expect = np.array([0.2]) if n == 1 else np.linspace(0.2, 1.0, n)
    np.testing.assert_allclose(r.phases, expect, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.times, (expect - 0.2) / filt.phase_velocity, rtol=1e-12, atol=1e-12)
    assert r.controlled.shape == (n, model.controlled_idx.size)


def test_rollout_lookahead_past_the_end_starts_at_one(model):
    r = BipFilter(model, FilterConfig(stillness_false_alarm=0.0)).rollout(n_samples=3, lookahead_s=1e3)
    np.testing.assert_array_equal(r.phases, [1.0, 1.0, 1.0])


def test_rollout_with_zero_phase_velocity_has_infinite_times_except_now(model):
    filt = BipFilter(model, FilterConfig(initial_phase=0.3))
    filt.reset(phase_velocity=0.0)
    r = filt.rollout(n_samples=4)
    assert r.times[0] == 0.0 and np.all(np.isinf(r.times[1:]))
    r = filt.rollout(time_step=0.1)
    assert r.phases.size == filt.config.max_rollout_samples
    np.testing.assert_allclose(r.times[:3], [0.0, 0.1, 0.2])


def test_rollout_by_time_step_stops_at_phase_one_exactly(model):
    filt = BipFilter(model, FilterConfig(stillness_false_alarm=0.0))
    filt.reset(phase_velocity=0.5)
    np.testing.assert_array_equal(filt.rollout(time_step=0.5).phases, [0.0, 0.25, 0.5, 0.75, 1.0])
    np.testing.assert_array_equal(filt.rollout(time_step=0.5, lookahead_s=1.0).phases, [0.5, 0.75, 1.0])
    assert filt.rollout(time_step=0.5, lookahead_s=1e3).phases.size == 1


@pytest.mark.parametrize('kwargs, message', [
    ({}, 'give exactly one of n_samples or time_step'),
    ({'n_samples': 3, 'time_step': 0.1}, 'give exactly one of n_samples or time_step'),
    ({'n_samples': 0}, 'n_samples must be >= 1, got 0'),
    ({'time_step': -0.1}, 'time_step must be > 0, got -0.1'),
    ({'time_step': 0.0}, 'time_step must be > 0, got 0.0'),
])
def test_bad_rollout_request_is_refused(model, kwargs, message):
    with pytest.raises(ValueError, match='^' + re.escape(message) + '$'):
        BipFilter(model).rollout(**kwargs)


def test_gaussian_basis_of_the_reference_matches_the_package_basis():
    for n, width in ((1, None), (7, None), (9, 0.05)):
        b = GaussianBasis(n, width)
        for p in (0.0, 0.37, 1.0):
            v, dv = basis_row(p, n, width)
            np.testing.assert_allclose(v, b.values(p)[0], rtol=1e-13)
            np.testing.assert_allclose(dv, b.derivatives(p)[0], rtol=1e-12, atol=1e-14)


# ---------------------------------------------------------------------- noise and likelihood

def test_set_noise_changes_the_filter_exactly_as_the_dense_reference(model, demos):
    """Run with one noise setting, switch mid-interaction (same dt, so a stale cached Q would
    show), run on: state and covariance match a dense EKF switched the same way."""
    cfg = FilterConfig(full_covariance=True, phase_accel_noise=1e-3, measurement_noise_scale=1.0)
    fast, dense = BipFilter(model, cfg), DenseEkf(model, cfg)
    y, _ = sample_demo(90, np.array([1.1, 0.9]), demos[1], np.random.default_rng(21))
    feed(fast, dense, y, 15)
    fast.set_noise(0.8, 6.0)
    dense.cfg = dataclasses.replace(cfg, phase_accel_noise=0.8, measurement_noise_scale=6.0)
    dense.R = np.diag(model.noise_var[model.observed_idx] * 6.0)
    for k in range(15, 40):
        fast.assimilate(y[k, :2], 1.0 / RATE)
        dense.predict(1.0 / RATE)
        dense.update(y[k, :2])
    np.testing.assert_allclose(fast.mean(), dense.mu, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(fast.covariance(), dense.P, rtol=1e-8, atol=1e-12)
    assert fast.phase_accel_noise == 0.8
    assert fast.config.phase_accel_noise == 0.8 and fast.config.measurement_noise_scale == 6.0
    assert cfg.phase_accel_noise == 1e-3 and cfg.measurement_noise_scale == 1.0   # not mutated


def test_set_noise_differs_from_keeping_the_old_noise(model, demos):
    """The switch is visible: the same observations after set_noise give another state."""
    y, _ = sample_demo(90, np.array([1.1, 0.9]), demos[1], np.random.default_rng(22))
    kept, switched = BipFilter(model), BipFilter(model)
    feed(kept, None, y, 10)
    feed(switched, None, y, 10)
    np.testing.assert_array_equal(kept.mean(), switched.mean())
    switched.set_noise(0.5, 3.0)
    for k in range(10, 20):
        kept.assimilate(y[k, :2], 1.0 / RATE)
        switched.assimilate(y[k, :2], 1.0 / RATE)
    assert np.max(np.abs(kept.mean() - switched.mean())) > 1e-6
    assert kept.phase_std != switched.phase_std


def test_set_noise_keeps_the_state_and_a_negative_phase_noise_means_the_models(model, demos):
    f = BipFilter(model, FilterConfig(phase_accel_noise=0.3))
    y, _ = sample_demo(60, np.array([1.0, 1.0]), demos[1], np.random.default_rng(4))
    feed(f, None, y, 8)
    mean, cov_phase, n = f.mean(), f.phase_std, f.n_updates
    f.set_noise(-1.0, 2.0)
    np.testing.assert_array_equal(f.mean(), mean)
    assert f.phase_std == cov_phase and f.n_updates == n
    expected = 1e-3 if model.phase_accel_noise is None else model.phase_accel_noise
    assert f.phase_accel_noise == expected
    np.testing.assert_array_equal(f._R_diag, model.noise_var[model.observed_idx] * 2.0)


@pytest.mark.parametrize('q, scale, message', [
    (float('inf'), 1.0, 'filter config phase_accel_noise must be finite, got inf'),
    (0.1, 0.0, 'filter config measurement_noise_scale must be > 0'),
    (0.1, float('inf'), 'filter config measurement_noise_scale must be a finite number >= 0, '
                        'got inf'),
])
def test_set_noise_refuses_bad_values_and_keeps_the_old_ones(model, q, scale, message):
    f = BipFilter(model, FilterConfig(phase_accel_noise=0.2, measurement_noise_scale=1.5))
    with pytest.raises(ValueError, match='^' + re.escape(message) + '$'):
        f.set_noise(q, scale)
    assert f.config.phase_accel_noise == 0.2 and f.config.measurement_noise_scale == 1.5
    assert f.phase_accel_noise == 0.2


@pytest.mark.parametrize('field', ['measurement_noise_scale', 'min_phase_velocity'])
def test_infinite_scale_or_minimum_velocity_is_refused(field):
    with pytest.raises(ValueError, match='^' + re.escape(
            f'filter config {field} must be a finite number >= 0, got inf') + '$'):
        FilterConfig(**{field: float('inf')}).validate()


def test_log_likelihood_is_the_gaussian_density_of_the_innovation(model, demos):
    """Each update's ``last_log_likelihood`` is log N(z; h, S) of its scaled observation, with
    the innovation and its covariance from the dense reference (scipy computes the density)."""
    from scipy.stats import multivariate_normal
    # the dense reference is the paper's filter: per-sample assimilation, no still-hand rules
    cfg = FilterConfig(measurement_noise_scale=0.7, stillness_false_alarm=0.0)
    fast, dense = BipFilter(model, cfg), DenseEkf(model, cfg)
    assert fast.last_log_likelihood == 0.0 and type(fast.last_log_likelihood) is float
    y, _ = sample_demo(90, np.array([1.3, 0.8]), demos[1], np.random.default_rng(9))
    got = []
    for k in range(25):
        dt = 0.0 if k == 0 else 1.0 / RATE
        fast.assimilate(y[k, :2], dt)
        dense.predict(dt)
        dense.update(y[k, :2])
        want = multivariate_normal(mean=np.zeros(2), cov=dense.innovation_cov).logpdf(
            dense.innovation)
        assert fast.last_log_likelihood == pytest.approx(want, rel=1e-9, abs=1e-9)
        got.append(fast.last_log_likelihood)
    assert len(set(got)) == len(got)          # a new value every update
    fast.reset()
    assert fast.last_log_likelihood == 0.0


def test_log_likelihood_of_a_single_observed_dof(demos):
    """One observed DoF: the constant term is 0.5 log(2 pi) once (not per some other count)."""
    from scipy.stats import norm
    model = BipModel.train(demos[0], [0], n_basis=6, sample_rate_hz=RATE)
    cfg = FilterConfig(stillness_false_alarm=0.0)     # the paper's filter, as the reference
    fast, dense = BipFilter(model, cfg), DenseEkf(model, cfg)
    y, _ = sample_demo(60, np.array([1.0, 1.0]), demos[1], np.random.default_rng(2))
    for k in range(5):
        dt = 0.0 if k == 0 else 1.0 / RATE
        fast.assimilate(y[k, :1], dt)
        dense.predict(dt)
        dense.update(y[k, :1])
        want = norm(0.0, np.sqrt(dense.innovation_cov[0, 0])).logpdf(dense.innovation[0])
        assert fast.last_log_likelihood == pytest.approx(want, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize('model_q, override, expected', [
    (None, None, 1e-3),           # untuned model, no override: the default
    (0.37, None, 0.37),           # the model's own (tuned) noise
    (0.37, -1.0, 0.37),           # a negative override means the model's
    (None, -0.5, 1e-3),
    (0.37, 0.0, 0.0),             # 0 is a valid override (no phase noise)
    (0.37, 2.5, 2.5),
])
def test_resolve_phase_accel_noise(model, model_q, override, expected):
    from bip_ros.core.filter_config import resolve_phase_accel_noise
    m = dataclasses.replace(model, phase_accel_noise=model_q)
    got = resolve_phase_accel_noise(m, override)
    assert got == expected and type(got) is float
    assert BipFilter(m, FilterConfig(phase_accel_noise=override)).phase_accel_noise == expected


# ---------------------------------------------------------------- the still-hand rules
# (bip_ros.core.stillness hooks in the filter; references: the dense EKF, fed the rule's
# documented schedule by hand)

def _paper(**kw):
    return FilterConfig(stillness_false_alarm=0.0, **kw)


def _regions(model, false_alarm=1e-3):
    from bip_ros.core.stillness import rest_regions
    return rest_regions(model, false_alarm)


def _prior_hand(model, phase):
    """The prior mean observed hand at ``phase`` (reference basis, data units)."""
    mu = np.concatenate([[0.0, 0.0], model.mean_w])
    return np.array([dense_curve(model, mu, d, [phase])[0] for d in model.observed_idx])


def _known_phase_update(dense, y):
    """The dense EKF update with the phase column of H zero: the weights conditioned on an
    observation at a known phase (the replay of a wait longer than the prior's rest)."""
    m, n = dense.m, dense.mu.size
    obs = list(m.observed_idx)
    z = (np.asarray(y) - m.offset[obs]) / m.scale[obs]
    H = np.zeros((len(obs), n))
    h = np.zeros(len(obs))
    for k, d in enumerate(obs):
        lo, hi = dense.blocks[d]
        phi, _ = basis_row(dense.mu[0], int(m.bases[d].n_basis), m.bases[d].width)
        h[k] = phi @ dense.mu[2 + lo:2 + hi]
        H[k, 2 + lo:2 + hi] = phi
    K = dense.P @ H.T @ np.linalg.inv(H @ dense.P @ H.T + dense.R)
    dense.mu = dense.mu + K @ (z - h)
    A = np.eye(n) - K @ H
    dense.P = A @ dense.P @ A.T + K @ dense.R @ K.T
    dense.clip()


@pytest.mark.parametrize('value', [1.0, 1.5, -0.1, -1e-300, float('nan'), float('inf'),
                                   float('-inf')])
def test_bad_stillness_false_alarm_is_refused_with_its_message(model, value):
    from bip_ros.core.filter_config import check_false_alarm
    message = f'filter config stillness_false_alarm must lie in [0, 1), got {value}'
    with pytest.raises(ValueError, match='^' + re.escape(message) + '$'):
        FilterConfig(stillness_false_alarm=value).validate()
    with pytest.raises(ValueError, match='^' + re.escape(message) + '$'):
        check_false_alarm(value)
    with pytest.raises(ValueError, match='^' + re.escape(message) + '$'):
        BipFilter(model, FilterConfig(stillness_false_alarm=value))


@pytest.mark.parametrize('value', [0.0, 1e-12, 0.5, 1.0 - 1e-12])
def test_stillness_false_alarm_in_0_1_is_accepted(value):
    from bip_ros.core.filter_config import check_false_alarm
    FilterConfig(stillness_false_alarm=value).validate()
    assert check_false_alarm(value) is None


def test_stillness_false_alarm_default_is_bip_nodes():
    from bip_ros.params import node_spec
    default = FilterConfig().stillness_false_alarm
    assert default == 1e-3 == node_spec('bip_node')['stillness_false_alarm'].default
    assert type(default) is float


def test_zero_false_alarm_is_the_paper_filter_through_both_rests(model, demos):
    """Still hand before and after the reach, rules off: the dense EKF step by step."""
    y, _ = sample_demo(60, np.array([1.1, 0.9]), demos[1], np.random.default_rng(4))
    y = y[:, :2]
    data = np.concatenate([np.repeat(y[:1], 25, axis=0), y, np.repeat(y[-1:], 40, axis=0)])
    cfg = _paper(full_covariance=True)
    fast, dense = BipFilter(model, cfg), DenseEkf(model, cfg)
    assert not fast.waiting
    for k, yk in enumerate(data):
        dt = 0.0 if k == 0 else 1.0 / RATE
        fast.assimilate(yk, dt)
        dense.predict(dt)
        dense.update(yk)
        assert not fast.waiting and fast.phase_velocity == fast.mean()[1]
        np.testing.assert_allclose(fast.mean(), dense.mu, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(fast.covariance(), dense.P, rtol=1e-7, atol=1e-12)
    assert fast.n_updates == data.shape[0]


def test_waiting_holds_the_phase_and_rolls_out_the_rest(model):
    reg = _regions(model)
    assert 0.0 < reg.onset_phase < reg.rest_phase < 1.0
    filt = BipFilter(model)
    start = filt.mean().copy()
    roll0 = filt.rollout(n_samples=2).controlled[0]
    assert filt.waiting and filt.phase_velocity == 0.0
    y0 = _prior_hand(model, 0.0)
    t = 0.0
    for k in range(45):
        dt = 0.0 if k == 0 else 1.0 / RATE
        t += dt
        filt.assimilate(y0 + 1e-4 * (k % 2), dt)
        assert filt.waiting and filt.phase == 0.0 and filt.phase_velocity == 0.0
        assert filt.time == t and filt.n_updates == 0
    np.testing.assert_array_equal(filt.mean(), start)      # nothing conditioned yet
    assert filt._mu_a[1] == model.phase_velocity_mean       # kept, only reported as 0
    filt.predict(0.5)
    assert filt.time == t + 0.5 and filt.phase == 0.0
    r = filt.rollout(time_step=0.1, with_std=True)
    np.testing.assert_array_equal(r.phases, np.zeros(r.phases.size))
    np.testing.assert_allclose(r.controlled, np.repeat(roll0[None], r.phases.size, 0), rtol=1e-12)
    filt.reset()
    assert filt.waiting and filt.time == 0.0


def test_no_wait_from_the_onset_phase_on(model, demos):
    """Starting at (or past) the prior's onset there is nothing to wait for: with the hand
    moving at the prior's pace, the paper's filter while the phase stays before the end rest."""
    reg = _regions(model)
    for phase in (reg.onset_phase, 0.5 * (reg.onset_phase + reg.rest_phase)):
        fast = BipFilter(model, FilterConfig(initial_phase=phase))
        dense = DenseEkf(model, FilterConfig(initial_phase=phase))
        assert not fast.waiting and fast.phase_velocity == model.phase_velocity_mean
        for k in range(10):
            dt = 0.0 if k == 0 else 1.0 / RATE
            y0 = _prior_hand(model, phase + k * model.phase_velocity_mean / RATE)
            fast.assimilate(y0, dt)
            dense.predict(dt)
            dense.update(y0)
            assert fast.phase < reg.rest_phase and not fast.paused
            np.testing.assert_allclose(fast.mean(), dense.mu, rtol=1e-9, atol=1e-12)
    assert BipFilter(model, FilterConfig(initial_phase=0.5 * reg.onset_phase)).waiting


def _onset_data(model, demos, n_held):
    """``n_held`` still samples at the prior's start hand, then a reach that has moved."""
    y, _ = sample_demo(60, np.array([1.0, 1.0]), demos[1], np.random.default_rng(6))
    y0 = _prior_hand(model, 0.0)
    reach = y0 + (y[:, :2] - y[0, :2]) + 0.3 * np.linspace(0.5, 1.0, y.shape[0])[:, None]
    return np.concatenate([np.repeat(y0[None], n_held, axis=0), reach[:12]])


def test_a_short_wait_is_the_paper_filter(model, demos):
    """The hand moves before the prior's rest has passed: the held samples are replayed in real
    time, which is the paper's filter exactly."""
    reg = _regions(model)
    n_held = 3
    assert (n_held / RATE) * model.phase_velocity_mean < reg.onset_phase
    data = _onset_data(model, demos, n_held)
    # the partner's own tempo (test_onset_tempo.py) is the one other rule after the onset
    fast, dense = BipFilter(model, FilterConfig(onset_tempo=False)), DenseEkf(model, _paper())
    for k, yk in enumerate(data):
        dt = 0.0 if k == 0 else 1.0 / RATE
        fast.assimilate(yk, dt)
        dense.predict(dt)
        dense.update(yk)
        assert fast.waiting == (k < n_held)
        if not fast.waiting:
            assert fast.phase < reg.rest_phase
            np.testing.assert_allclose(fast.mean(), dense.mu, rtol=1e-9, atol=1e-12)
            assert fast.time == pytest.approx(k / RATE, abs=1e-12)
    assert fast.n_updates == data.shape[0]


def _long_wait_reference(model, data, n_held, velocity=None):
    """The dense EKF through a wait of ``n_held`` samples and the onset sample ``data[n_held]``
    by the documented rule; returns (dense, onset time, phase before the onset update)."""
    reg = _regions(model)
    v0, var0 = model.phase_velocity_mean, model.phase_velocity_var
    dense = DenseEkf(model, _paper(full_covariance=True))
    if velocity is not None:
        dense.mu[1] = velocity
    times, t = [], 0.0
    for k in range(n_held):
        t += 0.0 if k == 0 else 1.0 / RATE
        times.append(t)
    t_on = t + 1.0 / RATE
    t_rest = t_on - reg.onset_phase / v0
    assert t_rest > 0.0                                    # a long wait
    prev = t_rest
    for tk, yk in zip(times, data[:n_held]):
        if tk < t_rest:
            _known_phase_update(dense, yk)
        else:
            dense.predict(tk - prev)
            dense.update(yk)
            prev = tk
    dense.predict(t_on - prev)
    dense.mu[0] = max(dense.mu[0], reg.onset_phase)
    dense.mu[1] = max(dense.mu[1], v0)
    dense.P[1, 1] = max(dense.P[1, 1], var0)
    phase_on = float(dense.mu[0])
    dense.update(data[n_held])
    return dense, t_on, phase_on


@pytest.mark.parametrize('n_held, velocity', [(12, None), (40, None), (40, 0.9)])
def test_a_long_wait_is_replayed_at_the_start_then_restarts_at_the_onset(model, demos, n_held,
                                                                          velocity):
    """Held samples older than the prior's rest (onset phase / mean velocity before the onset)
    are conditioned on at the initial phase, the later ones in real time; then the phase is at
    least the onset phase, the velocity (mean, variance) at least the prior's."""
    reg = _regions(model)
    v0 = model.phase_velocity_mean
    data = _onset_data(model, demos, n_held)
    fast = BipFilter(model, FilterConfig(full_covariance=True, onset_tempo=False))
    if velocity is not None:                       # a fast start is kept (above the prior's)
        fast.reset(phase_velocity=velocity)
    dense, t_on, _ = _long_wait_reference(model, data, n_held, velocity)
    if velocity is not None:
        assert dense.mu[1] > 1.5 * v0
    for k, yk in enumerate(data[:n_held + 1]):
        fast.assimilate(yk, 0.0 if k == 0 else 1.0 / RATE)
    assert not fast.waiting and fast.time == t_on
    assert fast.phase >= reg.onset_phase - 0.02 and fast.phase_velocity > 0.5 * v0
    np.testing.assert_allclose(fast.mean(), dense.mu, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(fast.covariance(), dense.P, rtol=1e-6, atol=1e-11)
    for yk in data[n_held + 1:]:                           # then the paper's filter
        if fast.phase >= reg.rest_phase:
            break
        fast.assimilate(yk, 1.0 / RATE)
        dense.predict(1.0 / RATE)
        dense.update(yk)
        np.testing.assert_allclose(fast.mean(), dense.mu, rtol=1e-8, atol=1e-10)


def _end_rest_run(model, hand, false_alarm=1e-3, phase=0.5, velocity=0.02, seconds=2.0):
    """A slow filter started in the end rest (phase ``phase`` at t = 0), fed ``hand(k)``."""
    filt = BipFilter(model, FilterConfig(initial_phase=phase, stillness_false_alarm=false_alarm))
    filt.reset(phase_velocity=velocity)
    out = []
    for k in range(int(seconds * RATE) + 1):
        filt.assimilate(hand(k), 0.0 if k == 0 else 1.0 / RATE)
        out.append((filt.time, filt.phase, filt.phase_velocity))
    return filt, np.array(out)


def test_end_rest_still_hand_reaches_phase_one_when_the_demonstrations_would(model):
    """Still hand in the end rest: the phase runs on to 1 by the time the demonstrations, at
    their mean velocity, would have gone from the start phase to 1 (here (1 - 0.5) / v0 s),
    on a straight line in time; a faster filter is left alone and a slower rule-free one
    stays slow."""
    reg = _regions(model)
    assert reg.rest_phase < 0.5
    v0 = model.phase_velocity_mean
    t_end = 0.5 / v0
    y1 = _prior_hand(model, 1.0)
    filt, out = _end_rest_run(model, lambda k: y1)
    t, ph, vel = out.T
    assert vel[0] == pytest.approx(0.02, abs=0.01)          # first sample: no reference yet
    before = (t > 0) & (t < t_end)
    floor = (1.0 - ph[before]) / (t_end - t[before])
    assert np.all(vel[before] >= floor - 1e-12)             # at least what ends at t_end
    assert np.sum(np.isclose(vel[before], floor, rtol=1e-12, atol=0)) >= 10   # ... and binds
    assert np.all(ph[t >= t_end] > 0.99) and np.all(ph[t < t_end - 0.3] < 0.98)
    # rules off, or a partner too slow for the rule (t_end passed): the slow velocity stays
    _, off = _end_rest_run(model, lambda k: y1, false_alarm=0.0)
    assert off[-1, 1] < 0.6 and np.all(off[1:, 2] < 0.05)
    fast, out_fast = _end_rest_run(model, lambda k: y1, velocity=0.6, seconds=0.5)
    dense = DenseEkf(model, _paper(initial_phase=0.5))     # above the floor: the paper's
    dense.mu[1] = 0.6
    for k in range(out_fast.shape[0]):
        dense.predict(0.0 if k == 0 else 1.0 / RATE)
        dense.update(y1)
    assert np.all(out_fast[:, 2] > 0.5)
    np.testing.assert_allclose(fast.mean(), dense.mu, rtol=1e-9, atol=1e-12)


def test_end_rest_moving_hand_keeps_the_paper_filter(model):
    """A hand that keeps moving in the end rest (each sample leaves the last): no floor; the
    filter is the paper's (dense reference) step by step."""
    y1 = _prior_hand(model, 1.0)

    def hand(k):
        return y1 + 0.3 * (k % 2)

    filt, out = _end_rest_run(model, hand, seconds=1.0)
    dense = DenseEkf(model, _paper(initial_phase=0.5))
    dense.mu[1] = 0.02
    for k in range(out.shape[0]):
        dense.predict(0.0 if k == 0 else 1.0 / RATE)
        dense.update(hand(k))
    np.testing.assert_allclose(filt.mean(), dense.mu, rtol=1e-9, atol=1e-12)


def test_end_rest_hand_that_moves_once_then_rests_gets_the_floor_again(model):
    y1 = _prior_hand(model, 1.0)
    v0 = model.phase_velocity_mean

    def hand(k):
        return y1 + (0.3 if k >= 15 else 0.0)              # one move at 0.5 s, then still

    _, out = _end_rest_run(model, hand, seconds=1.0)
    t, ph, vel = out.T
    floor = (1.0 - ph) / (0.5 / v0 - t)
    assert np.all(vel[1:15] >= floor[1:15] - 1e-12)
    assert np.all(vel[16:] >= floor[16:] - 1e-12)


def test_the_end_rest_deadline_counts_from_the_onset(model, demos):
    """The end-rest rule aims at phase 1 by when the demonstrations, at their mean velocity,
    would have got there from the phase (re)started at the onset: ``t_on + (1 - phase_on) /
    v0`` after a long wait (reference: the dense replay), ``(1 - phase_0) / v0`` from a reset."""
    v0 = model.phase_velocity_mean
    n_held = 40
    data = _onset_data(model, demos, n_held)
    _, t_on, phase_on = _long_wait_reference(model, data, n_held)
    filt = BipFilter(model)
    assert filt._t_end == pytest.approx(1.0 / v0, rel=1e-12)
    for k, yk in enumerate(data[:n_held + 1]):
        filt.assimilate(yk, 0.0 if k == 0 else 1.0 / RATE)
    assert filt._t_end == pytest.approx(t_on + (1.0 - phase_on) / v0, rel=1e-12)
    filt.reset()
    assert filt._t_end == pytest.approx(1.0 / v0, rel=1e-12)
    other = BipFilter(model, FilterConfig(initial_phase=0.25))
    assert other._t_end == pytest.approx(0.75 / v0, rel=1e-12)


def test_end_rest_prediction_before_any_observation_has_no_floor(model):
    filt = BipFilter(model, FilterConfig(initial_phase=0.5))
    filt.reset(phase_velocity=0.02)
    filt.predict(0.5)
    assert filt.phase_velocity == 0.02 and filt.phase == pytest.approx(0.51, abs=1e-12)


def test_end_rest_starts_at_the_rest_phase_itself(model):
    """Started exactly at the rest phase with a still hand: the second sample already has the
    floor (the first one is the reference)."""
    reg = _regions(model)
    v0 = model.phase_velocity_mean
    y1 = _prior_hand(model, 1.0)
    _, out = _end_rest_run(model, lambda k: y1, phase=reg.rest_phase, seconds=0.2)
    t, ph, vel = out.T
    t_end = (1.0 - reg.rest_phase) / v0
    assert vel[0] < 0.05
    assert vel[1] >= (1.0 - ph[1]) / (t_end - t[1]) - 1e-12 and vel[1] > 0.2


def test_end_rest_reference_is_a_copy_of_the_callers_array(model):
    """A caller that reuses one buffer for its observations: the hand that moved in place is
    still seen to have moved (no floor: the paper's filter, dense reference)."""
    y1 = _prior_hand(model, 1.0)
    filt = BipFilter(model, FilterConfig(initial_phase=0.5))
    filt.reset(phase_velocity=0.02)
    dense = DenseEkf(model, _paper(initial_phase=0.5))
    dense.mu[1] = 0.02
    buf = y1.copy()
    for k in range(3):
        buf[:] = y1 + 0.3 * (k % 2)                     # moved, then back, in place
        filt.assimilate(buf, 0.0 if k == 0 else 1.0 / RATE)
        dense.predict(0.0 if k == 0 else 1.0 / RATE)
        dense.update(buf.copy())
    np.testing.assert_allclose(filt.mean(), dense.mu, rtol=1e-9, atol=1e-12)
    assert filt.phase_velocity < 0.1


def test_min_phase_velocity_clamps_the_velocity_only(model):
    filt = BipFilter(model, _paper(min_phase_velocity=0.2))
    filt.reset(phase_velocity=0.05)
    filt.predict(0.1)
    assert filt.phase_velocity == 0.2 and filt.phase == pytest.approx(0.005, abs=1e-15)
    np.testing.assert_array_equal(filt.mean()[2:], model.mean_w)


def test_end_rest_includes_the_rest_phase_itself(model):
    """At exactly the rest phase, with the hand still, the floor applies ([rest_phase, 1])."""
    reg = _regions(model)
    filt = BipFilter(model, FilterConfig(initial_phase=reg.rest_phase))
    filt.reset(phase_velocity=0.0)
    filt._end_still = True                          # the hand was seen still in the end rest
    filt.predict(0.1)
    t_end = (1.0 - reg.rest_phase) / model.phase_velocity_mean
    assert filt.phase == reg.rest_phase
    # the prediction's clip evaluates the floor at the clock after the step
    assert filt.time == 0.1
    assert filt.phase_velocity == pytest.approx((1.0 - reg.rest_phase) / (t_end - 0.1),
                                                rel=1e-12)


def test_end_rest_reference_is_where_the_hand_last_moved(model):
    """A hand drifting in small steps: still relative to where it last moved until the drift
    adds up past the threshold (not relative to the previous sample)."""
    reg = _regions(model)
    y1 = _prior_hand(model, 1.0)
    d = np.sqrt(0.3 * reg.test.threshold / reg.test.inv_var.sum()) * np.ones(y1.size)
    filt = BipFilter(model, FilterConfig(initial_phase=0.5))
    seen = []
    for k in range(5):
        filt.assimilate(y1 + k * d, 0.0 if k == 0 else 1.0 / RATE)
        seen.append(filt._end_still)
    assert seen == [False, True, False, True, False]      # moved at 2 and 4 (1.2 x threshold)
    np.testing.assert_array_equal(filt._end_ref, y1 + 4 * d)
