"""Training the prior and the model file format."""
import json
import zipfile

import numpy as np
import pytest

from bip_ros.core.basis import GaussianBasis, fit_weights
from bip_ros.core.model import BipModel, ModelError
from bip_ros.core.synthetic import make_demos


@pytest.fixture(scope='module')
def model():
    demos, _, _ = make_demos(n_demos=30, n_obs=2, n_ctl=3, seed=0)
    return BipModel.train(demos, slice(0, 2), dof_names=['a', 'b', 'c', 'd', 'e'],
                          units=['m', 'm', 'Pa', 'Pa', 'Pa'], n_basis=8)


def test_basis_derivative_matches_finite_difference():
    b = GaussianBasis(7, 0.12)
    phase = np.linspace(0, 1, 11)
    h = 1e-6
    fd = (b.values(phase + h) - b.values(phase - h)) / (2 * h)
    np.testing.assert_allclose(b.derivatives(phase), fd, rtol=1e-6, atol=1e-8)
    v, dv = b.values_and_derivatives(0.37)
    np.testing.assert_allclose(v, b.values(0.37)[0])
    np.testing.assert_allclose(dv, b.derivatives(0.37)[0])


def test_weight_fit_reproduces_a_smooth_curve():
    phase = np.linspace(0, 1, 200)
    y = np.sin(2 * np.pi * phase) + phase ** 2
    w, resid = fit_weights(phase, y, GaussianBasis(15), ridge=1e-8)
    assert np.sqrt(np.mean(resid ** 2)) < 1e-2


def test_prior_mean_is_the_mean_of_the_demo_weights():
    demos, _, _ = make_demos(n_demos=10, n_obs=1, n_ctl=1, seed=1)
    m = BipModel.train(demos, [0], n_basis=6, scale=False, cov_ridge=0.0)
    basis = GaussianBasis(6)
    W = []
    for d in demos:
        phase = np.linspace(0, 1, d.shape[0])
        w, _ = fit_weights(phase, d, basis, 1e-6)
        W.append(w.T.ravel())
    np.testing.assert_allclose(m.mean_w, np.mean(W, axis=0), rtol=1e-10, atol=1e-12)
    # Eq. 8: phase velocity prior from 1 / T_i (T_i as a duration at 30 Hz)
    rates = [30.0 / (d.shape[0] - 1) for d in demos]
    assert m.phase_velocity_mean == pytest.approx(np.mean(rates))


def test_prior_covariance_is_positive_definite_with_fewer_demos_than_weights():
    demos, _, _ = make_demos(n_demos=12, n_obs=3, n_ctl=27, seed=2)
    m = BipModel.train(demos, slice(0, 3), n_basis=15)   # 450 weights from 12 demos
    assert m.n_weights == 450
    assert 0.0 < m.shrinkage <= 1.0
    np.linalg.cholesky(m.cov_w)
    assert np.linalg.cond(m.cov_w) < 1e12


def test_constant_dof_keeps_a_positive_variance():
    demos, _, _ = make_demos(n_demos=12, n_obs=1, n_ctl=2, seed=3)
    demos = [np.column_stack([d, np.full(d.shape[0], 2.5e5)]) for d in demos]
    m = BipModel.train(demos, [0], n_basis=5)
    np.linalg.cholesky(m.cov_w)
    assert m.mean_trajectory(5)[:, 3] == pytest.approx(2.5e5)


def test_model_file_round_trips(model, tmp_path):
    path = tmp_path / 'model.bip'
    model.save(path)
    assert path.is_file() and not (tmp_path / 'model.bip.npz').exists()
    loaded = BipModel.load(path)
    assert loaded.dof_names == model.dof_names and loaded.units == model.units
    np.testing.assert_array_equal(loaded.observed_idx, model.observed_idx)
    for name in ('offset', 'scale', 'mean_w', 'cov_w', 'noise_var'):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(model, name))
    assert loaded.phase_velocity_mean == model.phase_velocity_mean
    assert loaded.bases == model.bases


def _rewrite(path, out, header_edit=None, arrays_edit=None):
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    header = json.loads(arrays['header'].tobytes().decode())
    if header_edit:
        header_edit(header)
    if arrays_edit:
        arrays_edit(arrays)
    arrays['header'] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    with open(out, 'wb') as fh:
        np.savez(fh, **arrays)


@pytest.mark.parametrize('case, message', [
    ('truncated', 'not a bip_ros model file'),
    ('garbage', 'not a bip_ros model file'),
    ('empty', 'not a bip_ros model file'),
    ('version', 'format version 99'),
    ('format', 'not a bip_ros model file'),
    ('cov_shape', 'cov_w has shape'),
    ('names', 'DoF names'),
    ('nan', 'NaN'),
    ('missing', 'lacks noise_var'),
    ('not_pd', 'not positive definite'),
    ('pickle', 'not a bip_ros model file'),
])
def test_corrupt_or_wrong_shaped_model_files_are_refused(model, tmp_path, case, message):
    good = tmp_path / 'good.bip'
    model.save(good)
    bad = tmp_path / 'bad.bip'
    raw = good.read_bytes()
    if case == 'truncated':
        bad.write_bytes(raw[: len(raw) // 2])
    elif case == 'garbage':
        bad.write_bytes(b'\x00garbage' * 50)
    elif case == 'empty':
        bad.write_bytes(b'')
    elif case == 'version':
        _rewrite(good, bad, header_edit=lambda h: h.update(format_version=99))
    elif case == 'format':
        _rewrite(good, bad, header_edit=lambda h: h.update(format='other'))
    elif case == 'cov_shape':
        _rewrite(good, bad, arrays_edit=lambda a: a.update(cov_w=a['cov_w'][:-1, :-1]))
    elif case == 'names':
        _rewrite(good, bad, header_edit=lambda h: h.update(dof_names=h['dof_names'][:-1]))
    elif case == 'nan':
        def edit(a):
            a['mean_w'] = a['mean_w'].copy()
            a['mean_w'][0] = np.nan
        _rewrite(good, bad, arrays_edit=edit)
    elif case == 'missing':
        _rewrite(good, bad, arrays_edit=lambda a: a.pop('noise_var'))
    elif case == 'not_pd':
        _rewrite(good, bad, arrays_edit=lambda a: a.update(cov_w=-np.eye(a['cov_w'].shape[0])))
    elif case == 'pickle':
        with zipfile.ZipFile(bad, 'w') as zf:
            zf.writestr('header.npy', np.lib.format.magic(1, 0) + b'x')
        arr = np.array([{'a': 1}], dtype=object)
        with open(bad, 'wb') as fh:
            np.savez(fh, header=arr)
    with pytest.raises(ModelError, match=message) as info:
        BipModel.load(bad)
    assert '\n' not in str(info.value)
    assert str(bad) in str(info.value)


def test_model_for_another_dof_set_is_refused(model):
    with pytest.raises(ModelError, match="DoF 0 is 'a', expected 'x'"):
        model.check_compatible(dof_names=['x', 'b', 'c', 'd', 'e'])
    with pytest.raises(ModelError, match='3 controlled DoFs, expected 27'):
        model.check_compatible(controlled_names=[f'm{i}' for i in range(27)])


def test_training_input_errors_are_clear():
    with pytest.raises(ModelError, match='no demonstrations'):
        BipModel.train([], [0])
    with pytest.raises(ModelError, match='shape'):
        BipModel.train([np.zeros((10, 3)), np.zeros((10, 4))], [0])
    with pytest.raises(ModelError, match='NaN'):
        BipModel.train([np.full((10, 3), np.nan)], [0])
    with pytest.raises(ModelError, match='observed and one controlled'):
        BipModel.train([np.random.rand(10, 3)], slice(0, 3))
