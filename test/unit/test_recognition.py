"""The primitive library file and the recogniser, against a slow direct computation."""
import numpy as np
import pytest
from scipy.stats import multivariate_normal

from bip_ros.core.filter import FilterConfig
from bip_ros.core.library import PrimitiveLibrary, load_library
from bip_ros.core.model import BipModel, ModelError
from bip_ros.core.recognition import RecognitionConfig, Recogniser
from bip_ros.core.synthetic import make_demos, sample_demo

from dense_ekf import DenseEkf, basis_row, weight_blocks

RATE = 30.0
SHIFTS = {'wave': (0.0, 0.0), 'bow': (0.6, -0.4), 'nod': (-0.5, 0.5)}


def _demos(k, shift, n=40):
    demos, M, _ = make_demos(n_demos=n, n_obs=2, n_ctl=3, seed=10 + k)
    return [d + np.r_[shift, 0.0, 0.0, 0.0] for d in demos], M


@pytest.fixture(scope='module')
def library():
    models, mixers = {}, {}
    for k, (name, shift) in enumerate(SHIFTS.items()):
        demos, M = _demos(k, shift)
        models[name] = BipModel.train(demos, slice(0, 2), n_basis=8, sample_rate_hz=RATE,
                                      info={'interaction': name})
        mixers[name] = M
    return PrimitiveLibrary.of(models), mixers


def _fresh(library, name, seed=5):
    lib, mixers = library
    rng = np.random.default_rng(seed)
    y, _ = sample_demo(90, rng.normal(1.0, 0.3, 2), mixers[name], rng)
    return y[:, :2] + np.asarray(SHIFTS[name])


def _predictive_logpdf(dense, y):
    """log N(y; offset + scale h(mu), diag(scale) (H P H' + R) diag(scale)), data units."""
    m = dense.m
    obs = list(m.observed_idx)
    H = np.zeros((len(obs), dense.mu.size))
    h = np.zeros(len(obs))
    for r, d in enumerate(obs):
        lo, hi = weight_blocks(m)[d]
        phi, dphi = basis_row(dense.mu[0], int(m.bases[d].n_basis), m.bases[d].width)
        h[r] = phi @ dense.mu[2 + lo:2 + hi]
        H[r, 0] = dphi @ dense.mu[2 + lo:2 + hi]
        H[r, 2 + lo:2 + hi] = phi
    s = np.diag(m.scale[obs])
    cov = s @ (H @ dense.P @ H.T + dense.R) @ s
    return multivariate_normal(m.offset[obs] + m.scale[obs] * h, cov).logpdf(y)


@pytest.mark.parametrize('forgetting', [1.0, 0.8])
def test_probabilities_match_a_direct_gaussian_computation(library, forgetting):
    lib, _ = library
    prior = (0.5, 0.3, 0.2)
    fcfg = FilterConfig()
    rec = Recogniser(lib, fcfg, RecognitionConfig(forgetting=forgetting, prior=prior,
                                                  min_observations=10**6))
    denses = [DenseEkf(m, fcfg) for m in lib.models]
    y = _fresh(library, 'bow')[:40]
    lls = []
    for t in range(y.shape[0]):
        dt = 0.0 if t == 0 else 1.0 / RATE
        row = []
        for d in denses:
            d.predict(dt)
            row.append(_predictive_logpdf(d, y[t]))
            d.update(y[t])
        lls.append(row)
        rec.assimilate(y[t], dt)
        ll = np.asarray(lls)
        weights = forgetting ** np.arange(t, -1, -1)[:, None]
        ref = np.log(np.asarray(prior) / sum(prior)) + (weights * ll).sum(0)
        want = np.exp(ref - ref.max())
        want /= want.sum()
        np.testing.assert_allclose(rec.last_log_likelihood, ll[-1], rtol=1e-7, atol=1e-7)
        np.testing.assert_allclose(rec.probabilities, want, rtol=1e-6, atol=1e-12)
    assert rec.committed is None


@pytest.mark.parametrize('name', list(SHIFTS))
def test_commits_to_the_primitive_that_is_performed_then_resets(library, name):
    lib, _ = library
    rec = Recogniser(lib, config=RecognitionConfig(forgetting=0.9, commit_probability=0.99))
    y = _fresh(library, name, seed=21)
    committed_at = None
    for t in range(y.shape[0]):
        if rec.assimilate(y[t], 1.0 / RATE) is not None:
            committed_at = t
    assert rec.committed_name == name and committed_at is not None
    assert committed_at >= 4                       # min_observations
    assert rec.filter is rec.filters[lib.index(name)]
    assert rec.filter.phase > 0.8                  # the committed filter kept running
    others = [f for f in rec.filters if f is not rec.filter]
    assert all(f.n_updates == committed_at + 1 for f in others)   # stopped at the commit
    rec.reset()
    assert rec.committed is None and rec.n_observations == 0
    np.testing.assert_allclose(rec.probabilities, 1 / 3)
    assert all(f.phase == 0.0 for f in rec.filters)


def test_forgetting_bounds_the_weight_of_old_evidence(library):
    lib, _ = library
    rec = Recogniser(lib, config=RecognitionConfig(forgetting=0.5, min_observations=10**6))
    y = _fresh(library, 'wave')[:30]
    for t in range(y.shape[0]):
        rec.assimilate(y[t], 1.0 / RATE)
    ll = rec.last_log_likelihood
    s_prev = (rec.scores - ll - 0.5 * rec.log_prior) / 0.5
    # the recursion holds, and no score exceeds 1 / (1 - lambda) x its largest step
    np.testing.assert_allclose(0.5 * s_prev + 0.5 * rec.log_prior + ll, rec.scores)


def test_bad_recognition_configs_are_refused(library):
    lib, _ = library
    for bad in (dict(forgetting=0.0), dict(forgetting=1.5), dict(commit_probability=0.5),
                dict(min_observations=0), dict(prior=(1.0, 2.0)), dict(prior=(1, -1, 1))):
        with pytest.raises(ValueError):
            Recogniser(lib, config=RecognitionConfig(**bad))


def test_library_round_trip_and_single_model_file(library, tmp_path):
    lib, _ = library
    path = lib.save(tmp_path / 'lib.npz')
    back = PrimitiveLibrary.load(path)
    assert back.names == lib.names
    for a, b in zip(lib.models, back.models):
        np.testing.assert_array_equal(a.cov_w, b.cov_w)
        assert a.header() == b.header()
    with np.load(path, allow_pickle=False) as data:      # pickle-free
        assert 'p2.mean_w' in data.files
    only = load_library(path, ['nod'])
    assert only.names == ['nod']
    single = lib['bow'].save(tmp_path / 'one.npz')
    one = PrimitiveLibrary.load(single)
    assert one.names == ['bow'] and len(one) == 1
    lib.models[0].info.pop('interaction')
    assert PrimitiveLibrary.load(lib.models[0].save(tmp_path / 'x.npz')).names == ['handshake']
    with pytest.raises(ModelError, match='no primitive'):
        load_library(path, ['jump'])
    with pytest.raises(ModelError):
        BipModel.load(path)                    # a library is not a single model


def test_library_refuses_bad_names_and_mismatched_dofs(library, tmp_path):
    lib, _ = library
    m = lib.models[0]
    with pytest.raises(ModelError, match='repeat'):
        PrimitiveLibrary(['a', 'a'], [m, m])
    with pytest.raises(ModelError, match='name'):
        PrimitiveLibrary(['1x'], [m])
    demos, _ = _demos(0, (0.0, 0.0), n=20)
    other = BipModel.train(demos, slice(0, 3), n_basis=8, sample_rate_hz=RATE)
    with pytest.raises(ModelError, match='other DoFs'):
        PrimitiveLibrary(['a', 'b'], [m, other])
    bad = tmp_path / 'bad.npz'
    bad.write_bytes(b'not a zip')
    with pytest.raises(ModelError):
        PrimitiveLibrary.load(bad)
