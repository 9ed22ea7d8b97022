"""Model validation and loading behaviours that mutation testing found unchecked: one each.

Each bad model must be refused with the exact one-line message that names what is wrong.
"""
import dataclasses
import json
import re

import numpy as np
import pytest

from bip_ros.core.basis import GaussianBasis
from bip_ros.core.model import BipModel, ModelError

D, B = 3, 6


def small(**changes) -> BipModel:
    """A hand-built valid model: 3 DoFs of 2 bases each, DoF 0 observed, identity prior."""
    fields = dict(dof_names=['a', 'b', 'c'], units=['m', 'Pa', 'Pa'], observed_idx=np.array([0]),
                  bases=[GaussianBasis(2)] * D, offset=np.zeros(D), scale=np.ones(D),
                  mean_w=np.zeros(B), cov_w=np.eye(B), noise_var=np.ones(D), phase_var=1e-4,
                  phase_velocity_mean=1.0, phase_velocity_var=0.1, sample_rate_hz=30.0,
                  n_demos=3, shrinkage=0.5, training={'n_basis': 2}, info={'source': 'test'})
    fields.update(changes)
    return BipModel(**fields)


def refused(model: BipModel, message: str) -> None:
    with pytest.raises(ModelError, match='^' + re.escape(message) + '$'):
        model.validate()


def test_the_hand_built_model_is_valid():
    small().validate()


@pytest.mark.parametrize('changes', [
    {'units': ['m', 'Pa']},
    {'bases': [GaussianBasis(2)] * 2 + [GaussianBasis(1), GaussianBasis(1)]},
    {'dof_names': ['a', 'a', 'c']},
], ids=['units', 'bases', 'duplicate names'])
def test_dof_lists_must_have_one_unique_entry_per_dof(changes):
    refused(small(**changes), 'DoF names, units and bases must have one unique entry per DoF')


def test_bases_must_add_up_to_the_weights():
    refused(small(bases=[GaussianBasis(3), GaussianBasis(2), GaussianBasis(2)]),
            'bases add up to 7 weights, mean_w has 6')


@pytest.mark.parametrize('name, value, shape', [
    ('offset', np.zeros(2), '(2,), expected (3,)'),
    ('scale', np.ones(4), '(4,), expected (3,)'),
    ('noise_var', np.ones((3, 1)), '(3, 1), expected (3,)'),
    ('mean_w', np.zeros((B, 1)), '(6, 1), expected (6,)'),
    ('cov_w', np.eye(5), '(5, 5), expected (6, 6)'),
])
def test_wrong_array_shape_is_named(name, value, shape):
    refused(small(**{name: value}), f'{name} has shape {shape}')


@pytest.mark.parametrize('name', ['offset', 'scale', 'noise_var', 'mean_w', 'cov_w'])
def test_non_finite_array_is_named(name):
    arr = getattr(small(), name).copy()
    arr.flat[0] = np.nan
    refused(small(**{name: arr}), f'{name} contains NaN or inf')


@pytest.mark.parametrize('obs', [[[0]], [], [0, 1, 2], [-1], [3], [0, 0]],
                         ids=['2-D', 'empty', 'all DoFs', 'negative', 'past the end', 'repeated'])
def test_observed_indices_must_be_a_proper_subset(obs):
    idx = np.array(obs, dtype=int)
    refused(small(observed_idx=idx),
            f'observed DoF indices {idx.tolist()} are not a proper subset of 0..2')


@pytest.mark.parametrize('name, value', [('scale', 0.0), ('scale', -1.0), ('noise_var', 0.0),
                                         ('noise_var', -0.5)])
def test_scale_and_noise_variance_must_be_positive(name, value):
    arr = np.ones(D)
    arr[1] = value
    refused(small(**{name: arr}), 'scale and noise variance must be positive')


def test_model_file_with_negative_noise_is_refused_on_load(tmp_path):
    model = small()
    model.noise_var = np.array([1.0, -1.0, 1.0])
    path = model.save(tmp_path / 'neg.npz')
    with pytest.raises(ModelError, match='scale and noise variance must be positive'):
        BipModel.load(path)


@pytest.mark.parametrize('name', ['phase_var', 'phase_velocity_var', 'phase_velocity_mean',
                                  'sample_rate_hz'])
@pytest.mark.parametrize('value', [0.0, -1.0, float('nan')])
def test_scalar_prior_fields_must_be_positive(name, value):
    refused(small(**{name: value}), f'{name} must be positive, got {value}')


@pytest.mark.parametrize('i, j, delta', [(0, 1, 1e-9), (2, 3, 1e-7)], ids=['absolute', 'relative'])
def test_asymmetric_weight_covariance_is_refused(i, j, delta):
    cov = np.eye(B)
    cov[2, 3] = cov[3, 2] = 0.5
    cov[i, j] += delta
    refused(small(cov_w=cov), 'cov_w is not symmetric')


def test_rounding_level_asymmetry_is_accepted():
    cov = np.eye(B)
    cov[2, 3] = cov[3, 2] = 0.5
    cov[2, 3] += 1e-13
    small(cov_w=cov).validate()


def test_indefinite_weight_covariance_is_refused():
    cov = np.eye(B)
    cov[0, 0] = -1.0
    refused(small(cov_w=cov), 'cov_w is not positive definite')


# ---------------------------------------------------------------------- load

def test_load_round_trips_every_header_field(tmp_path):
    model = small(n_demos=7, shrinkage=0.25, training={'n_basis': 2, 'noise_inflation': 25.0},
                  info={'source': 'hand', 'n': 3})
    got = BipModel.load(model.save(tmp_path / 'm.npz'))
    assert got.n_demos == 7 and isinstance(got.n_demos, int)
    assert got.shrinkage == 0.25
    assert got.training == model.training and got.info == model.info
    assert got.observed_idx.dtype.kind == 'i'
    for name in ('offset', 'scale', 'mean_w', 'cov_w', 'noise_var'):
        assert getattr(got, name).dtype == np.float64


def rewrite(path, header=None, drop=(), **arrays):
    """Rewrite the model file at ``path``: a new header (a dict, or raw bytes as an array), fewer
    arrays (``drop``) or other arrays."""
    with np.load(path) as data:
        content = {k: np.array(data[k]) for k in data.files if k not in drop}
    if isinstance(header, dict):
        header = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    if header is not None:
        content['header'] = header
    content.update(arrays)
    with open(path, 'wb') as fh:
        np.savez(fh, **content)
    return path


def test_header_without_training_and_info_loads_with_empty_dicts(tmp_path):
    model = small()
    header = model.header()
    del header['training'], header['info']
    got = BipModel.load(rewrite(model.save(tmp_path / 'm.npz'), header))
    assert got.training == {} and got.info == {}


def test_missing_header_field_is_named(tmp_path):
    model = small()
    header = model.header()
    del header['phase_var']
    path = rewrite(model.save(tmp_path / 'm.npz'), header)
    load_refused(path, "bad model header field (KeyError: 'phase_var')")


def load_refused(path, message):
    with pytest.raises(ModelError, match='^' + re.escape(f'{path}: {message}') + '$'):
        BipModel.load(path)


def test_missing_file_message(tmp_path):
    load_refused(tmp_path / 'none.npz', 'no such model file')


def test_not_a_zip_file_message(tmp_path):
    path = tmp_path / 'junk.npz'
    path.write_bytes(b'PK\x03\x04 not really a zip')
    load_refused(path, 'not a bip_ros model file (BadZipFile: File is not a zip file)')


def test_unreadable_file_without_an_error_text(tmp_path, monkeypatch):
    path = small().save(tmp_path / 'm.npz')

    def fail(*args, **kwargs):
        raise OSError()
    monkeypatch.setattr(np, 'load', fail)
    load_refused(path, 'not a bip_ros model file (OSError: unreadable)')


def test_missing_arrays_are_listed(tmp_path):
    path = rewrite(small().save(tmp_path / 'm.npz'), drop=('cov_w', 'noise_var'))
    load_refused(path, 'model file lacks cov_w, noise_var')


def test_header_that_is_not_json(tmp_path):
    path = small().save(tmp_path / 'm.npz')
    rewrite(path, header=np.frombuffer(b'{not json', dtype=np.uint8))
    load_refused(path, 'model header is not valid JSON')


def test_header_of_another_format(tmp_path):
    header = small().header()
    header['format'] = 'other.format'
    path = rewrite(small().save(tmp_path / 'm.npz'), header)
    load_refused(path, "not a bip_ros model file (format 'other.format')")


def test_header_that_is_not_an_object(tmp_path):
    path = small().save(tmp_path / 'm.npz')
    rewrite(path, header=np.frombuffer(b'[1, 2]', dtype=np.uint8))
    load_refused(path, 'bad model header')


def test_invalid_model_file_names_the_file_and_the_problem(tmp_path):
    model = small()
    model.phase_var = -1.0
    load_refused(model.save(tmp_path / 'm.npz'), 'phase_var must be positive, got -1.0')


def test_check_compatible_names_the_first_mismatch():
    with pytest.raises(ModelError, match="^model observed DoF 0 is 'a', expected 'x'$"):
        small().check_compatible(observed_names=['x'])
    small().check_compatible(dof_names=['a', 'b', 'c'], observed_names=['a'],
                             controlled_names=['b', 'c'])


def test_replace_keeps_a_valid_model_valid():
    dataclasses.replace(small()).validate()


# ---------------------------------------------------------------------- format-2 noise fields

TUNING = {'grid': [1e-4, 1e-3, 1e-2], 'mean_log_likelihood': [-3.5, -2.25, -2.75], 'folds': 5,
          'chosen': 1e-3}


@pytest.mark.parametrize('q', [float('-inf'), -1e-9, -2.0, float('nan'), float('inf')])
def test_phase_accel_noise_must_be_finite_and_not_negative(q):
    refused(small(phase_accel_noise=q), f'phase_accel_noise must be a finite number >= 0, got {q}')


@pytest.mark.parametrize('q', [None, 0.0, 1e-12, 0.04])
def test_phase_accel_noise_none_zero_or_positive_is_accepted(q):
    small(phase_accel_noise=q).validate()


def test_load_keeps_phase_noise_tuning_and_lag_exactly(tmp_path):
    from bip_ros.core.leadlag import LagModel
    lag = LagModel(np.array([0.02, 0.05]), np.array([0.1, 0.3]), 'bench').to_dict()
    model = small(phase_accel_noise=0.0123456789012345, noise_tuning=TUNING, control_lag=lag)
    got = BipModel.load(model.save(tmp_path / 'm.npz'))
    assert got.phase_accel_noise == 0.0123456789012345 and type(got.phase_accel_noise) is float
    assert got.noise_tuning == TUNING and got.control_lag == lag
    assert got.header() == model.header()


def test_a_filter_from_a_loaded_model_runs_the_saved_noise(tmp_path):
    """The loaded model's filter is the original's: same process noise, same likelihoods."""
    from bip_ros.core.filter import BipFilter
    model = small(phase_accel_noise=0.25, mean_w=np.linspace(-1.0, 1.0, B))
    got = BipModel.load(model.save(tmp_path / 'm.npz'))
    a, b = BipFilter(model), BipFilter(got)
    assert a.phase_accel_noise == b.phase_accel_noise == 0.25
    for k in range(12):
        y = np.array([0.1 * k])
        a.assimilate(y, 0.05)
        b.assimilate(y, 0.05)
        assert a.last_log_likelihood == b.last_log_likelihood
    np.testing.assert_array_equal(a.mean(), b.mean())
    assert a.phase_std == b.phase_std and a.phase_velocity_std == b.phase_velocity_std


def test_integer_phase_noise_in_the_header_loads_as_a_float(tmp_path):
    model = small()
    header = model.header()
    header['phase_accel_noise'] = 2
    got = BipModel.load(rewrite(model.save(tmp_path / 'm.npz'), header))
    assert got.phase_accel_noise == 2.0 and type(got.phase_accel_noise) is float


@pytest.mark.parametrize('value', ['absent', None])
def test_format_1_header_without_noise_fields_loads_untuned(tmp_path, value):
    model = small(phase_accel_noise=0.5, noise_tuning=TUNING)
    header = model.header()
    header['format_version'] = 1
    for key in ('phase_accel_noise', 'noise_tuning'):
        if value == 'absent':
            del header[key]
        else:
            header[key] = None
    got = BipModel.load(rewrite(model.save(tmp_path / 'm.npz'), header))
    assert got.phase_accel_noise is None
    assert got.noise_tuning == {} and isinstance(got.noise_tuning, dict)
    assert got.control_lag == {}


def test_model_file_with_negative_phase_noise_is_refused_on_load(tmp_path):
    model = small()
    header = model.header()
    header['phase_accel_noise'] = -0.5
    path = rewrite(model.save(tmp_path / 'm.npz'), header)
    load_refused(path, 'phase_accel_noise must be a finite number >= 0, got -0.5')


@pytest.mark.parametrize('version', [0, 3, '2', None])
def test_unreadable_format_version_message_lists_the_readable_ones(tmp_path, version):
    model = small()
    header = model.header()
    header['format_version'] = version
    path = rewrite(model.save(tmp_path / 'm.npz'), header)
    load_refused(path, f'model format version {version!r}, this bip_ros reads versions 1, 2')


def test_model_file_without_a_header_array(tmp_path):
    path = rewrite(small().save(tmp_path / 'm.npz'), drop=('header',))
    load_refused(path, 'model file lacks header')


@pytest.mark.parametrize('lag, message', [
    ({'dead_time_s': [0.1, 0.1]}, "control_lag: 'tau_s'"),
    ({'dead_time_s': [0.1], 'tau_s': [0.1, 0.2]},
     'control_lag: lag model: dead_time_s and tau_s need one value per muscle'),
    ({'dead_time_s': [0.1, 0.1, 0.1], 'tau_s': [0.2, 0.2, 0.2]},
     'control_lag has 3 muscles, the model controls 2'),
])
def test_bad_control_lag_is_refused_naming_the_problem(lag, message):
    refused(small(control_lag=lag), message)
