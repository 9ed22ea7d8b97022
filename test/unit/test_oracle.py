"""The known-phase oracle (bip_ros.core.evaluation) against dense Gaussian conditioning."""
import numpy as np
import pytest

from bip_ros.core.evaluation import (CHECKPOINTS, KnownPhaseOracle, evaluate_sequence,
                                     oracle_sequence, true_phase_linear)
from bip_ros.core.metrics import checkpoint_counts, rmse
from bip_ros.core.model import BipModel
from bip_ros.core.synthetic import make_demos, sample_demo


@pytest.fixture(scope='module')
def synthetic():
    demos, M, _ = make_demos(n_demos=50, n_obs=2, n_ctl=3, seed=5)
    model = BipModel.train(demos, slice(0, 2), n_basis=8, sample_rate_hz=30.0)
    y, _ = sample_demo(80, np.array([0.8, 1.2]), M, np.random.default_rng(3))
    return model, y


def dense_posterior_controlled(model, y, phases, at):
    """Slow reference: condition N(mean_w, cov_w) on every observation with the full
    (k D_o x B) observation matrix and invert the dense innovation covariance."""
    obs, ctl = model.observed_idx, model.controlled_idx
    sl = model.weight_slices()
    rows, z, r = [], [], []
    for k in range(y.shape[0]):
        for j, d in enumerate(obs):
            h = np.zeros(model.n_weights)
            h[sl[d]] = model.bases[d].values(phases[k])[0]
            rows.append(h)
            z.append((y[k, d] - model.offset[d]) / model.scale[d])
            r.append(model.noise_var[d])
    H, z = np.array(rows), np.array(z)
    S = H @ model.cov_w @ H.T + np.diag(r)
    w = model.mean_w + model.cov_w @ H.T @ np.linalg.solve(S, z - H @ model.mean_w)
    out = np.empty((len(at), len(ctl)))
    for j, d in enumerate(ctl):
        out[:, j] = model.bases[d].values(at) @ w[sl[d]]
    return model.offset[ctl] + model.scale[ctl] * out


def test_oracle_equals_dense_conditioning(synthetic):
    model, y = synthetic
    rng = np.random.default_rng(0)
    phases = np.sort(rng.uniform(0, 1, y.shape[0]))       # any true phases, not only linear
    oracle = KnownPhaseOracle(model)
    at = np.linspace(0, 1, 17)
    for k in range(y.shape[0]):
        oracle.observe(y[k, model.observed_idx], phases[k])
        if k in (0, 9, 40, y.shape[0] - 1):
            ref = dense_posterior_controlled(model, y[:k + 1], phases[:k + 1], at)
            np.testing.assert_allclose(oracle.predict(at), ref, rtol=1e-7, atol=1e-9)
    assert oracle.n_observations == y.shape[0]


def test_oracle_without_observations_is_the_prior_mean(synthetic):
    model, _ = synthetic
    oracle = KnownPhaseOracle(model)
    phases = np.linspace(0, 1, 11)
    np.testing.assert_allclose(oracle.predict(phases),
                               model.mean_trajectory(11)[:, model.controlled_idx], atol=1e-9)
    oracle.observe(np.zeros(2), 0.3)
    oracle.reset()
    assert oracle.n_observations == 0
    np.testing.assert_allclose(oracle.predict(phases),
                               model.mean_trajectory(11)[:, model.controlled_idx], atol=1e-9)


def test_oracle_sequence_scores_the_checkpoints_and_is_the_floor(synthetic):
    model, y = synthetic
    T = y.shape[0]
    out = oracle_sequence(model, y)
    phases = true_phase_linear(T)
    n = checkpoint_counts(T, CHECKPOINTS)[1]               # 50 %
    ref = dense_posterior_controlled(model, y[:n], phases[:n], phases[n:])
    assert out['rmse_50'] == pytest.approx(rmse(ref, y[n:, model.controlled_idx]), rel=1e-7)
    assert set(out) == {'rmse_25', 'rmse_50', 'rmse_75', 'rmse_100'}
    with pytest.raises(ValueError):
        oracle_sequence(model, y, true_phase=np.zeros(3))


def test_oracle_is_the_floor_of_the_ekf_on_average():
    """Not per sequence (a lucky filter can beat it once), but over several."""
    demos, M, _ = make_demos(n_demos=50, n_obs=2, n_ctl=3, seed=5)
    model = BipModel.train(demos, slice(0, 2), n_basis=8, sample_rate_hz=30.0)
    rng = np.random.default_rng(9)
    ekf, orc = [], []
    for T in (60, 75, 90, 105, 120, 135):
        y, _ = sample_demo(T, rng.normal(1.0, 0.3, 2), M, rng)
        ekf.append(evaluate_sequence(model, y)[0])
        orc.append(oracle_sequence(model, y))
    for key in ('rmse_25', 'rmse_50', 'rmse_75'):
        assert np.mean([o[key] for o in orc]) < np.mean([e[key] for e in ekf]), key


# ---------------------------------------------------------------- the temporal sweep's scoring
def test_sweep_scenarios_warp_time_as_documented():
    from bip_ros.experiment.temporal import Scenario, SweepConfig, scenarios
    assert Scenario('speed', 2.0).warp(3.0) == 6.0 and Scenario('speed', 0.5).duration_s == 20.0
    before = Scenario('pause_before', 2.0)
    assert [before.warp(t) for t in (0.5, 1.0, 2.5, 3.0, 5.0)] == [0.5, 1.0, 1.0, 1.0, 3.0]
    assert before.pause_window() == (1.0, 3.0) and before.duration_s == 12.0
    assert Scenario('pause_mid', 1.0).warp(3.0) == 2.5
    assert Scenario('still', 0.0).pause_window() is None
    names = [s.name for s in scenarios(SweepConfig.quick())]
    assert names[0] == 'speed x0.5' and names[-1] == 'still' and len(names) == 8


def test_score_replay_oracle_matches_oracle_sequence(synthetic):
    from bip_ros.experiment.temporal import score_replay
    model, y = synthetic
    phase = true_phase_linear(y.shape[0])
    got = score_replay(model, y, phase, 'oracle')
    want = oracle_sequence(model, y)
    for key in want:
        assert got[key] == pytest.approx(want[key], rel=1e-12), key
    assert got['phase_error_end'] == 0.0
    for method in ('ekf', 'ebip', 'prior'):
        out = score_replay(model, y, phase, method, pause=(0.5, 1.0),
                           filter_options={'ensemble_size': 32} if method == 'ebip' else None)
        assert all(np.isfinite(out[k]) for k in want), method
        assert 0.0 <= out['phase_error_end'] <= 1.0
