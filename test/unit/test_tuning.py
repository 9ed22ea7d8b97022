"""Noise from the data: cross-validation folds, the choice, and its home in the model."""
import json

import numpy as np
import pytest

from bip_ros.core.filter import BipFilter
from bip_ros.core.filter_config import (DEFAULT_PHASE_ACCEL_NOISE, FilterConfig,
                                        resolve_phase_accel_noise)
from bip_ros.core.model import BipModel, ModelError
from bip_ros.core.synthetic import make_demos
from bip_ros.core.tuning import TuningConfig, make_folds, observed_groups, train_tuned

SMALL = TuningConfig(noise_scales=(1.0, 30.0), phase_accel_noises=(1e-4, 1e-2),
                     max_eval_per_fold=3)


@pytest.fixture(scope='module')
def demos():
    return [np.asarray(d) for d in make_demos(n_demos=12, n_obs=2, n_ctl=2, seed=3,
                                              base_len=60)[0]]


def test_folds_leave_one_participant_out_or_k_fold():
    folds, how = make_folds(6, ['a', 'b', 'a', 'c', 'b', 'c'], 5, 0)
    assert how.startswith('leave-one-participant-out (3')
    assert [f.tolist() for f in folds] == [[0, 2], [1, 4], [3, 5]]
    folds, how = make_folds(10, None, 5, 0)
    assert how == '5-fold (seed 0)'
    assert sorted(np.concatenate(folds).tolist()) == list(range(10))
    assert make_folds(10, None, 5, 0)[0][0].tolist() == folds[0].tolist()    # seeded
    assert make_folds(4, ['a'] * 4, 3, 0)[1] == '3-fold (seed 0)'            # one id: k-fold


def test_groups_are_observed_dofs_by_unit():
    assert observed_groups(['m', 'm', '', 'Pa'], [0, 1, 2]) == {'m': [0, 1], 'observed': [2]}


def test_train_tuned_scores_every_candidate_and_saves_the_choice(demos, tmp_path):
    lines = []
    m = train_tuned(demos, slice(0, 2), tuning=SMALL, log=lines.append, n_basis=8)
    rec = m.noise_tuning
    assert len(rec['candidates']) == 4
    scores = [c['ctl'] for c in rec['candidates']]
    assert all(np.isfinite(scores))
    assert rec['chosen']['ctl'] <= min(scores) * 1.02 + 1e-12
    assert m.phase_accel_noise == rec['chosen']['phase_accel_noise']
    assert any('<- chosen' in line for line in lines)
    resid = BipModel.train(demos, slice(0, 2), n_basis=8, noise_inflation=1.0).noise_var
    scale = rec['chosen']['scales']['observed']
    assert np.allclose(m.noise_var[:2], resid[:2] * scale)
    loaded = BipModel.load(m.save(tmp_path / 'tuned.npz'))
    assert loaded.phase_accel_noise == m.phase_accel_noise
    assert loaded.noise_tuning == json.loads(json.dumps(m.noise_tuning))
    assert BipFilter(loaded).phase_accel_noise == m.phase_accel_noise


def test_train_tuned_is_deterministic(demos):
    a = train_tuned(demos, slice(0, 2), tuning=SMALL, n_basis=8)
    b = train_tuned(demos, slice(0, 2), tuning=SMALL, n_basis=8)
    assert a.noise_tuning == b.noise_tuning
    assert np.array_equal(a.noise_var, b.noise_var)


def test_fixed_values_skip_the_search(demos):
    m = train_tuned(demos, slice(0, 2), tuning=SMALL, n_basis=8, noise_inflation=25.0,
                    phase_accel_noise=2e-3)
    assert m.phase_accel_noise == 2e-3 and m.noise_tuning['candidates'] == []
    raw = BipModel.train(demos, slice(0, 2), n_basis=8)
    assert np.allclose(m.noise_var, raw.noise_var)          # the old x25 convention
    only_q = train_tuned(demos, slice(0, 2), tuning=SMALL, n_basis=8, noise_inflation=25.0)
    assert len(only_q.noise_tuning['candidates']) == 2


def test_filter_uses_the_models_noise_unless_overridden(demos):
    m = train_tuned(demos, slice(0, 2), tuning=SMALL, n_basis=8)
    assert resolve_phase_accel_noise(m) == m.phase_accel_noise
    assert resolve_phase_accel_noise(m, -1.0) == m.phase_accel_noise
    assert resolve_phase_accel_noise(m, 0.5) == 0.5
    assert BipFilter(m, FilterConfig(phase_accel_noise=0.0)).phase_accel_noise == 0.0
    raw = BipModel.train(demos, slice(0, 2), n_basis=8)
    assert raw.phase_accel_noise is None
    assert BipFilter(raw).phase_accel_noise == DEFAULT_PHASE_ACCEL_NOISE


def test_format_1_models_still_load(demos, tmp_path):
    path = BipModel.train(demos, slice(0, 2), n_basis=8).save(tmp_path / 'v2.npz')
    with np.load(path) as data:
        arrays = {k: np.array(data[k]) for k in data.files}
    header = json.loads(arrays['header'].tobytes().decode())
    header['format_version'] = 1
    for key in ('phase_accel_noise', 'noise_tuning'):
        header.pop(key)
    arrays['header'] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    old = tmp_path / 'v1.npz'
    with open(old, 'wb') as fh:
        np.savez(fh, **arrays)
    m = BipModel.load(old)
    assert m.phase_accel_noise is None and m.noise_tuning == {}
    header['format_version'] = 3
    arrays['header'] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    with open(old, 'wb') as fh:
        np.savez(fh, **arrays)
    with pytest.raises(ModelError, match='format version 3'):
        BipModel.load(old)


def test_update_records_the_predictive_log_likelihood(demos):
    m = train_tuned(demos, slice(0, 2), tuning=SMALL, n_basis=8)
    f = BipFilter(m, FilterConfig(full_covariance=True, stillness_false_alarm=0.0))
    y = demos[0][0, :2]
    # the predictive density of y by brute force: h and S from the dense state
    mu, P = f.mean(), f.covariance()
    sl = m.weight_slices()
    H = np.zeros((2, mu.size))
    h = np.zeros(2)
    for i, d in enumerate(m.observed_idx):
        v, dv = m.bases[d].values_and_derivatives(mu[0])
        h[i] = v @ mu[2 + sl[d].start:2 + sl[d].stop]
        H[i, 0] = dv @ mu[2 + sl[d].start:2 + sl[d].stop]
        H[i, 2 + sl[d].start:2 + sl[d].stop] = v
    S = H @ P @ H.T + np.diag(m.noise_var[m.observed_idx])
    r = m.to_scaled(y, m.observed_idx) - h
    want = -0.5 * (r @ np.linalg.solve(S, r) + np.linalg.slogdet(S)[1] + 2 * np.log(2 * np.pi))
    f.update(y)
    assert f.last_log_likelihood == pytest.approx(want, rel=1e-9)
