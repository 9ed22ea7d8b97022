"""The primitive library file and the recogniser, against a slow direct computation."""
import numpy as np
import pytest
from scipy.stats import multivariate_normal

from bip_ros.core.filter_config import FilterConfig
from bip_ros.core.library import PrimitiveLibrary, load_library
from bip_ros.core.model import BipModel, ModelError
from bip_ros.core.recognition import KEEP_UP_PROBABILITY, RecognitionConfig, Recogniser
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


def _with_noise(model, std):
    from dataclasses import replace
    var = model.noise_var.copy()
    var[model.observed_idx] = (std / model.scale[model.observed_idx]) ** 2
    return replace(model, noise_var=var)


@pytest.mark.parametrize('forgetting,std', [(1.0, None), (0.8, None), (0.9, 0.05)])
def test_probabilities_match_a_direct_gaussian_computation(library, forgetting, std):
    lib, _ = library
    prior = (0.5, 0.3, 0.2)
    # the dense reference is the paper's filter: per-sample assimilation, no still-hand rules
    fcfg = FilterConfig(stillness_false_alarm=0.0)
    rec = Recogniser(lib, fcfg, RecognitionConfig(forgetting=forgetting, prior=prior,
                                                  evidence='filter', min_observations=10**6,
                                                  observation_std_m=std))
    denses = [DenseEkf(m if std is None else _with_noise(m, std), fcfg) for m in lib.models]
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
    rec = Recogniser(lib, config=RecognitionConfig(forgetting=0.9, commit_probability=0.99,
                                                   evidence='filter'))
    y = _fresh(library, name, seed=21)
    committed_at = None
    for t in range(y.shape[0]):
        if rec.assimilate(y[t], 1.0 / RATE) is not None:
            committed_at = t
    assert rec.committed_name == name and committed_at is not None
    assert committed_at >= 4                       # min_observations
    assert rec.filter is rec.filters[lib.index(name)]
    assert rec.filter.phase > 0.8                  # the committed filter kept running
    others = [f for f in rec._lik_filters if f is not rec._lik_filters[lib.index(name)]]
    assert all(f.n_updates == committed_at + 1 for f in others)   # stopped at the commit
    # the tuned filter that drives the robot saw every observation, in order
    from bip_ros.core.filter import BipFilter
    ref = BipFilter(lib[name])
    for t in range(y.shape[0]):
        ref.assimilate(y[t], 1.0 / RATE)
    np.testing.assert_allclose(rec.filter.mean(), ref.mean(), rtol=1e-9, atol=1e-12)
    rec.reset()
    assert rec.committed is None and rec.n_observations == 0
    np.testing.assert_allclose(rec.probabilities, 1 / 3)
    assert all(f.phase == 0.0 and f.n_updates == 0 for f in rec.filters + rec._lik_filters)


def test_forgetting_discounts_old_evidence_geometrically(library):
    lib, _ = library
    exact = Recogniser(lib, config=RecognitionConfig(forgetting=1.0, min_observations=10**6,
                                                     evidence='filter'))
    forget = Recogniser(lib, config=RecognitionConfig(forgetting=0.5, min_observations=10**6,
                                                      evidence='filter'))
    y = _fresh(library, 'wave')[:30]
    lls = []
    for t in range(y.shape[0]):
        exact.assimilate(y[t], 1.0 / RATE)
        forget.assimilate(y[t], 1.0 / RATE)
        lls.append(exact.last_log_likelihood.copy())
    ll = np.asarray(lls)
    np.testing.assert_allclose(exact.scores, exact.log_prior + ll.sum(0), rtol=1e-9)
    w = 0.5 ** np.arange(ll.shape[0] - 1, -1, -1)[:, None]
    np.testing.assert_allclose(forget.scores, forget.log_prior + (w * ll).sum(0), rtol=1e-9)
    # with lambda = 0.5 the last 10 observations carry all but 2^-10 of the weight
    assert abs(forget.scores - (forget.log_prior + (w * ll)[-10:].sum(0))).max() \
        < 1e-3 * abs(ll).max()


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


def _trial(truth, probs, onset=1.0, duration=2.0):
    from bip_ros.sim.recognition_trials import Trial
    t = 0.5 + np.arange(len(probs)) / 10.0
    return Trial(truth, 'normal', onset, duration, t, np.asarray(probs, float), None, None,
                 ['a', 'b'])


def test_trial_answers_and_summaries_follow_their_definitions():
    from bip_ros.sim.recognition_trials import TrialSet
    # probabilities of 'a' rising through the thresholds at samples 3 (0.9) and 6 (0.999)
    pa = [0.5, 0.5, 0.6, 0.9, 0.95, 0.99, 0.999, 0.9999]
    good = _trial('a', [[p, 1 - p] for p in pa])
    bad = _trial('b', [[p, 1 - p] for p in pa])
    late = _trial('a', [[0.5, 0.5]] * 8)
    ts = TrialSet(['a', 'b'], [good, bad, late]).recommitted(0.999, min_observations=2)
    g, b, n = ts.trials
    assert g.committed_name == 'a' and g.commit_s == pytest.approx(0.5 + 0.6)
    assert g.commit_fraction == pytest.approx((1.1 - 1.0) / 2.0)
    assert b.committed_name == 'a' and n.committed_name is None
    assert g.answer_at(-0.6) is None                       # before the first sample
    assert ts.wrong_commits == pytest.approx(1 / 3)
    np.testing.assert_array_equal(ts.confusion(), [[1, 0, 1], [1, 0, 0]])
    np.testing.assert_allclose(ts.accuracy([1.0]), [1 / 3 + 1 / 3])   # good, and late ('a' wins ties)
    np.testing.assert_allclose(ts.committed_share([0.0, 0.06, 1.0]), [0, 2 / 3, 2 / 3])
    np.testing.assert_allclose(ts.commit_seconds(), [0.1, 0.1])
    # min_observations delays the commit even when the probability is there
    early = _trial('a', [[0.9999999, 1e-7]] * 4).recommitted(0.999, min_observations=3)
    assert early.commit_s == pytest.approx(0.7)


def test_commit_index_needs_the_same_primitive_over_the_threshold_k_times_in_a_row():
    from bip_ros.core.recognition import commit_index
    hi_a, hi_b, low = [0.995, 0.005], [0.005, 0.995], [0.6, 0.4]
    p = np.array([hi_a, hi_a, low, hi_a, hi_b, hi_b, hi_a, hi_a, hi_a])
    assert commit_index(p, 0.99, 1, 1) == 0
    assert commit_index(p, 0.99, 1, 2) == 1
    assert commit_index(p, 0.99, 1, 3) == 8          # a dip (row 2) and a switch (4) restart it
    assert commit_index(p, 0.99, 6, 2) == 5          # b held for rows 4, 5 (the 6th row)
    assert commit_index(p, 0.99, 7, 2) == 7          # min_observations counts rows from 1
    assert commit_index(p, 0.999, 1, 1) is None
    assert commit_index(p, 0.99, 1, 4) is None


@pytest.mark.parametrize('stable', [1, 4])
def test_recogniser_commits_where_commit_index_reads_its_probabilities(library, stable):
    from bip_ros.core.recognition import commit_index
    lib, _ = library
    y = _fresh(library, 'bow', seed=9)
    free = Recogniser(lib, config=RecognitionConfig(forgetting=0.9, evidence='filter',
                                                    min_observations=10**6))
    probs = []
    for t in range(y.shape[0]):
        free.assimilate(y[t], 1.0 / RATE)
        probs.append(free.probabilities)
    want = commit_index(np.asarray(probs), 0.99, 5, stable)
    assert want is not None
    rec = Recogniser(lib, config=RecognitionConfig(forgetting=0.9, evidence='filter',
                                                   commit_probability=0.99,
                                                   stable_samples=stable))
    got = next(t for t in range(y.shape[0]) if rec.assimilate(y[t], 1.0 / RATE) is not None)
    assert got == want and rec.committed_name == 'bow'
    with pytest.raises(ValueError):
        RecognitionConfig(stable_samples=0).validate()


def _members(path):
    import zipfile
    with zipfile.ZipFile(path) as z:
        return {n: z.read(n) for n in z.namelist()}


def test_model_and_library_files_keep_their_byte_layout(library, tmp_path):
    """Both file kinds go through one npz writer and reader (``core/model.py``): the shipped
    model re-saves member for member byte-identical, and a library written by hand in the
    documented layout loads and re-saves to the same bytes."""
    import json
    from pathlib import Path
    shipped = Path(__file__).resolve().parents[2] / 'models' / 'default_model.npz'
    resaved = BipModel.load(shipped).save(tmp_path / 'model.npz')
    assert _members(resaved) == _members(shipped)
    lib, _ = library
    header = {'format': 'bip_ros.library', 'format_version': 1,
              'primitives': [{'name': n, 'header': m.header()}
                             for n, m in zip(lib.names, lib.models)]}
    arrays = {f'p{i}.{k}': v for i, m in enumerate(lib.models) for k, v in m.arrays().items()}
    raw = np.frombuffer(json.dumps(header, sort_keys=True).encode(), dtype=np.uint8)
    with open(tmp_path / 'hand.npz', 'wb') as fh:
        np.savez(fh, header=raw, **arrays)
    back = PrimitiveLibrary.load(tmp_path / 'hand.npz')
    assert back.names == lib.names
    assert np.array_equal(back['bow'].cov_w, lib['bow'].cov_w)
    assert _members(back.save(tmp_path / 'again.npz')) == _members(tmp_path / 'hand.npz')
    assert not (tmp_path / 'again.npz.tmp').exists()


def test_an_unreadable_library_file_is_one_line_with_the_reason(tmp_path):
    bad = tmp_path / 'lib.npz'
    bad.write_bytes(b'PK\x03\x04 not really a zip')
    with pytest.raises(ModelError, match=r'^.*lib\.npz: not a bip_ros model file \(BadZipFile: '):
        PrimitiveLibrary.load(bad)
    with pytest.raises(ModelError, match='no such model file'):
        PrimitiveLibrary.load(tmp_path / 'none.npz')


def test_the_leading_primitive_keeps_up_and_commits_with_the_numbers_of_a_full_replay(library):
    """The leading primitive's own filter is fed each observation as it comes (so the commit
    does not replay the whole interaction), and the committed filter ends bit-identical to one
    reset, given the noise and fed every observation (dropouts' time carried) at the commit,
    over two interactions, a dropout and a noise change before the commit."""
    from bip_ros.core.filter import BipFilter
    lib, _ = library
    rec = Recogniser(lib, config=RecognitionConfig(forgetting=0.9, commit_probability=0.99,
                                                   evidence='filter'))
    for name, seed in (('bow', 21), ('nod', 22)):
        rec.reset()
        y = _fresh(library, name, seed=seed)
        seen, carry, noise, after, kept = [], 0.0, None, [], 0
        for t in range(y.shape[0]):
            if t == 7 and rec.committed is None:
                rec.advance(1.0 / RATE)                    # a dropout
                carry += 1.0 / RATE
                continue
            if t == 3:
                noise = (0.7, 1.3)
                rec.set_noise(*noise)
            was_committed = rec.committed is not None
            rec.assimilate(y[t], 1.0 / RATE)
            if was_committed:
                after.append(y[t])
                continue
            seen.append((y[t], carry + 1.0 / RATE))
            carry = 0.0
            if rec.committed is None and rec.probabilities[rec.leading] >= KEEP_UP_PROBABILITY:
                # kept up: it has had every observation so far (no replay left for a commit)
                lead = rec.filters[rec.leading]
                assert lead.time == pytest.approx(sum(dt for _, dt in seen), abs=1e-12)
                kept += 1
        assert kept >= 3
        assert rec.committed_name == name
        ref = BipFilter(lib[name])
        ref.set_noise(*noise)
        for v, dt in seen:
            ref.assimilate(v, dt)
        for v in after:
            ref.assimilate(v, 1.0 / RATE)
        assert np.array_equal(rec.filter.mean(), ref.mean())
        a, b = rec.rollout(time_step=0.1, with_std=True), ref.rollout(time_step=0.1,
                                                                      with_std=True)
        assert np.array_equal(a.controlled, b.controlled)
        assert np.array_equal(a.controlled_std, b.controlled_std)
