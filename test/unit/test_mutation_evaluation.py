"""The known-phase oracle (bip_ros.core.evaluation): behaviours that mutation testing found
unpinned, each against dense Gaussian conditioning written here (the full stacked observation
matrix, one solve with the dense innovation covariance)."""
import math

import numpy as np
import pytest

from bip_ros.core.evaluation import (CHECKPOINTS, KnownPhaseOracle, oracle_sequence,
                                     true_phase_linear)
from bip_ros.core.metrics import checkpoint_counts
from bip_ros.core.model import BipModel
from bip_ros.core.synthetic import make_demos, sample_demo


@pytest.fixture(scope='module')
def setup():
    demos, M, _ = make_demos(n_demos=30, n_obs=2, n_ctl=3, seed=11, base_len=60)
    model = BipModel.train(demos, slice(0, 2), n_basis=6, sample_rate_hz=30.0)
    y, _ = sample_demo(41, np.array([1.3, 0.7]), M, np.random.default_rng(4))
    return model, y


def dense_weights(model, y, phases, noise_scale=1.0):
    """Posterior mean of all weights (scaled units) given y[k, observed] at phases[k]."""
    sl = model.weight_slices()
    rows, z, r = [], [], []
    for k in range(y.shape[0]):
        for d in model.observed_idx:
            h = np.zeros(model.n_weights)
            h[sl[d]] = model.bases[d].values(phases[k])[0]
            rows.append(h)
            z.append((y[k, d] - model.offset[d]) / model.scale[d])
            r.append(model.noise_var[d] * noise_scale)
    if not rows:
        return model.mean_w.copy()
    H, z = np.array(rows), np.array(z)
    S = H @ model.cov_w @ H.T + np.diag(r)
    return model.mean_w + model.cov_w @ H.T @ np.linalg.solve(S, z - H @ model.mean_w)


def dense_controlled(model, w, at):
    sl = model.weight_slices()
    ctl = model.controlled_idx
    out = np.stack([model.bases[d].values(np.atleast_1d(at)) @ w[sl[d]] for d in ctl], axis=1)
    return model.offset[ctl] + model.scale[ctl] * out


def dense_rmse(a, b):
    return math.sqrt(float(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


@pytest.mark.parametrize('bad', [0.0, -1.0, math.nan, math.inf])
def test_a_bad_noise_scale_is_refused(setup, bad):
    with pytest.raises(ValueError, match='^measurement_noise_scale must be > 0$'):
        KnownPhaseOracle(setup[0], bad)


def test_weights_and_prediction_are_dense_conditioning_with_the_noise_scale(setup):
    model, y = setup
    phases = np.sort(np.random.default_rng(1).uniform(0, 1, y.shape[0]))
    ow, cw = model.weight_index(model.observed_idx), model.weight_index(model.controlled_idx)
    for scale in (1.0, 0.05, 40.0):
        oracle = KnownPhaseOracle(model, scale)
        w0_o, w0_c = oracle.weights()
        np.testing.assert_allclose(w0_o, model.mean_w[ow], atol=1e-9)
        np.testing.assert_allclose(w0_c, model.mean_w[cw], atol=1e-9)
        for k in range(12):
            oracle.observe(list(y[k, model.observed_idx]), phases[k])   # any sequence
        w = dense_weights(model, y[:12], phases[:12], scale)
        w_o, w_c = oracle.weights()
        np.testing.assert_allclose(w_o, w[ow], rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(w_c, w[cw], rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(oracle.predict(0.4), dense_controlled(model, w, 0.4),
                                   rtol=1e-7, atol=1e-9)
        assert oracle.predict(0.4).shape == (1, 3)
        assert oracle.n_observations == 12
    assert not np.allclose(KnownPhaseOracle(model, 40.0).model.noise_var, 0)   # model untouched
    np.testing.assert_array_equal(model.mean_w[ow], KnownPhaseOracle(model)._mu_o)


def test_the_prior_is_not_changed_by_observing(setup):
    model, y = setup
    mean_w, cov_w = model.mean_w.copy(), model.cov_w.copy()
    oracle = KnownPhaseOracle(model)
    for k in range(5):
        oracle.observe(y[k, :2], k / 4)
    oracle.reset()
    np.testing.assert_array_equal(model.mean_w, mean_w)
    np.testing.assert_array_equal(model.cov_w, cov_w)
    for k in range(5):
        oracle.observe(y[k, :2], k / 4)
    w = dense_weights(model, y[:5], np.arange(5) / 4)
    np.testing.assert_allclose(oracle.weights()[0], w[model.weight_index(model.observed_idx)],
                               rtol=1e-7, atol=1e-9)


def test_true_phase_linear():
    np.testing.assert_array_equal(true_phase_linear(5), [0.0, 0.25, 0.5, 0.75, 1.0])
    assert true_phase_linear(1).tolist() == [0.0]


@pytest.mark.parametrize('phase_kind', ['linear', 'warped'])
def test_oracle_sequence_is_dense_conditioning_at_every_checkpoint(setup, phase_kind):
    model, y = setup
    T = y.shape[0]
    phase = np.linspace(0, 1, T) if phase_kind == 'linear' else np.linspace(0, 1, T) ** 2
    scale = 1.0 if phase_kind == 'linear' else 3.0
    out = oracle_sequence(model, y, None if phase_kind == 'linear' else phase, scale)
    assert list(out) == ['rmse_25', 'rmse_50', 'rmse_75', 'rmse_100']
    ctl = model.controlled_idx
    for c, n in zip(CHECKPOINTS, checkpoint_counts(T, CHECKPOINTS)):
        w = dense_weights(model, y[:n], phase[:n], scale)
        if n < T:
            want = dense_rmse(dense_controlled(model, w, phase[n:]), y[n:, ctl])
        else:
            want = dense_rmse(dense_controlled(model, w, phase[-1:])[0], y[-1, ctl])
        assert out[f'rmse_{int(round(c * 100))}'] == pytest.approx(want, rel=1e-7), c


def test_oracle_sequence_reads_the_observed_columns_it_is_given(setup):
    model, y = setup
    swapped = y.copy()
    swapped[:, [0, 1]] = y[:, [1, 0]]
    want = oracle_sequence(model, y)
    got = oracle_sequence(model, swapped, observed_idx=np.array([1, 0]))
    for key in want:
        assert got[key] == pytest.approx(want[key], rel=1e-12)
    assert oracle_sequence(model, swapped)['rmse_50'] != pytest.approx(want['rmse_50'])


def test_oracle_sequence_refuses_a_true_phase_of_the_wrong_shape(setup):
    model, y = setup
    T = y.shape[0]
    with pytest.raises(ValueError, match=rf'^true_phase has shape \({T - 1},\), expected '
                                         rf'\({T},\)$'):
        oracle_sequence(model, y, true_phase=np.zeros(T - 1))
    with pytest.raises(ValueError, match='expected'):
        oracle_sequence(model, y, true_phase=np.zeros((T, 1)))


def test_oracle_sequence_accepts_lists(setup):
    model, y = setup
    phase = true_phase_linear(y.shape[0])
    a = oracle_sequence(model, y.tolist(), list(phase))
    b = oracle_sequence(model, y)
    assert a == pytest.approx(b, rel=1e-12)


def test_an_observation_of_any_shape_is_read_flat(setup):
    model, y = setup
    flat, row = KnownPhaseOracle(model), KnownPhaseOracle(model)
    for k in range(6):
        flat.observe(y[k, :2], k / 5)
        row.observe(y[k, :2][None, :], k / 5)                # (1, D_o): one observation
    np.testing.assert_array_equal(flat.weights()[0], row.weights()[0])
