"""The reach likelihood (core.reach) and the recogniser's reach evidence, against slow direct
computations."""
import numpy as np
import pytest
from scipy.special import logsumexp
from scipy.stats import multivariate_normal

from bip_ros.core.filter_config import FilterConfig
from bip_ros.core.library import PrimitiveLibrary
from bip_ros.core.model import BipModel
from bip_ros.core.reach import ReachConfig, ReachLikelihood, end_point_prior
from bip_ros.core.recognition import RecognitionConfig, Recogniser

RATE = 30.0
START = np.array([0.8, -0.25, -0.35])
ENDS = {'low': np.array([0.45, -0.25, -0.15]), 'mid': np.array([0.50, -0.03, 0.15]),
        'high': np.array([0.35, -0.27, 0.38])}


def _min_jerk(start, end, n_rest, n_move, n_hold, rng=None, noise=0.0):
    s = np.linspace(0.0, 1.0, n_move)
    s = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
    path = np.vstack([np.repeat(start[None], n_rest, 0), start + s[:, None] * (end - start),
                      np.repeat(end[None], n_hold, 0)])
    if rng is not None:
        path = path + noise * rng.standard_normal(path.shape)
    return path


def _demos(end, rng, n=12):
    """Hand (3 observed DoFs) and one controlled DoF following it."""
    out = []
    for _ in range(n):
        e = end + 0.03 * rng.standard_normal(3)
        st = START + 0.01 * rng.standard_normal(3)
        hand = _min_jerk(st, e, 20, int(rng.integers(40, 80)), 40, rng, 0.002)
        out.append(np.column_stack([hand, hand[:, 2] * 2.0 + 1.0]))
    return out


@pytest.fixture(scope='module')
def library():
    rng = np.random.default_rng(3)
    return PrimitiveLibrary.of({name: BipModel.train(_demos(e, rng), slice(0, 3), n_basis=10,
                                                      sample_rate_hz=RATE)
                                for name, e in ENDS.items()})


def _slow_log_likelihood(means, covs, cfg, y, y0, arrived=False):
    """Direct: a uniform mixture over the progress grid of full Gaussians (scipy)."""
    out = []
    for mu, S in zip(means, covs):
        terms = []
        for r in np.linspace(0.0, cfg.rho_max, cfg.n_rho):
            if arrived and r < cfg.arrived_progress:
                continue
            cov = r ** 2 * (S + cfg.goal_std_m ** 2 * np.eye(3)) \
                + cfg.observation_std_m ** 2 * np.eye(3)
            terms.append(multivariate_normal(y0 + r * (mu - y0), cov).logpdf(y))
        out.append(logsumexp(terms) - np.log(len(terms)))
    return np.array(out)


def _slow_demo_log_likelihood(models, cfg, y, y0, arrived=False):
    """Direct: the demonstrated-path hypothesis from sampled prior weights' phase grid."""
    out = []
    for m in models:
        obs = list(m.observed_idx)
        terms, lengths = [], []
        for ph in np.linspace(0.0, 1.0, cfg.n_phase):
            G = np.zeros((3, m.n_weights))
            for r, d in enumerate(obs):
                sl = m.weight_slices()[d]
                G[r, sl] = (m.bases[d].values(np.array([ph])).reshape(-1)
                            - m.bases[d].values(np.array([0.0])).reshape(-1))
            S = np.diag(m.scale[obs])
            mean = S @ G @ m.mean_w
            cov = S @ G @ m.cov_w @ G.T @ S + 2 * cfg.observation_std_m ** 2 * np.eye(3)
            terms.append(multivariate_normal(mean, cov).logpdf(y - y0))
            lengths.append(np.linalg.norm(mean))
        terms, lengths = np.array(terms), np.array(lengths)
        if arrived:
            terms = terms[lengths >= cfg.arrived_progress * lengths[-1]]
        out.append(logsumexp(terms) - np.log(terms.size))
    return np.array(out)


@pytest.mark.parametrize('arrived', [False, True])
def test_library_likelihood_mixes_straight_and_demonstrated_paths(library, arrived):
    cfg = ReachConfig(n_rho=11, n_phase=9, demo_path_weight=0.3)
    lik = ReachLikelihood.from_models(library.models, cfg)
    ends = [end_point_prior(m) for m in library.models]
    rng = np.random.default_rng(2)
    for _ in range(3):
        y0 = START + 0.02 * rng.normal(size=3)
        y = ENDS['mid'] + 0.05 * rng.normal(size=3)
        straight = _slow_log_likelihood([e[0] for e in ends], [e[1] for e in ends], cfg, y, y0,
                                        arrived)
        demo = _slow_demo_log_likelihood(library.models, cfg, y, y0, arrived)
        want = np.logaddexp(np.log(0.7) + straight, np.log(0.3) + demo)
        np.testing.assert_allclose(lik.log_likelihood(y, y0, arrived), want, rtol=1e-8)


def test_log_likelihood_matches_a_direct_gaussian_mixture():
    rng = np.random.default_rng(0)
    means = [rng.normal(size=3) for _ in range(3)]
    covs = []
    for _ in range(3):
        a = 0.1 * rng.normal(size=(3, 3))
        covs.append(a @ a.T)
    cfg = ReachConfig(observation_std_m=0.02, goal_std_m=0.03, rho_max=1.2, n_rho=13)
    lik = ReachLikelihood(means, covs, cfg)
    for _ in range(5):
        y0, y = rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(lik.log_likelihood(y, y0),
                                   _slow_log_likelihood(means, covs, cfg, y, y0), rtol=1e-9)


def test_end_point_prior_is_the_phase_one_marginal_of_the_weight_prior(library):
    m = library.models[0]
    mean, cov = end_point_prior(m)
    np.testing.assert_allclose(mean, m.mean_trajectory(11)[-1, m.observed_idx], atol=1e-12)
    rng = np.random.default_rng(1)
    W = rng.multivariate_normal(m.mean_w, m.cov_w, 20000)
    ends = []
    for d in m.observed_idx:
        sl = m.weight_slices()[d]
        ends.append(W[:, sl] @ m.bases[d].values(np.array([1.0])).reshape(-1))
    ends = m.from_scaled(np.array(ends).T, m.observed_idx)
    np.testing.assert_allclose(cov, np.cov(ends.T), rtol=0.05, atol=0.05 * cov.diagonal().max())
    assert np.linalg.norm(mean - ENDS['low']) < 0.03


def test_a_reach_is_scored_by_where_it_goes_not_when():
    lik = ReachLikelihood([ENDS[k] for k in ENDS], [1e-3 * np.eye(3)] * 3)
    for k, name in enumerate(ENDS):
        # any point on the way to a primitive's end point, early or late, favours it
        for frac in (0.2, 0.5, 1.0):
            ll = lik.log_likelihood(START + frac * (ENDS[name] - START), START)
            assert int(np.argmax(ll)) == k
    # a displacement far past every end point is unlikely under all of them
    far = lik.log_likelihood(START + 3.0 * (ENDS['low'] - START), START)
    near = lik.log_likelihood(ENDS['low'], START)
    assert far.max() < near.max() - 50


def _run(rec, y):
    probs, commit = [], None
    for t in range(y.shape[0]):
        if rec.assimilate(y[t], 1.0 / RATE) is not None:
            commit = t
        probs.append(rec.probabilities)
    return np.array(probs), commit


def test_recogniser_reach_evidence_is_the_snapshot_of_the_smoothed_path(library):
    cfg = RecognitionConfig(min_observations=10**6, prior=(0.5, 0.3, 0.2),
                            start_samples=3, smoothing_samples=4)
    rec = Recogniser(library, config=cfg)
    lik = ReachLikelihood.from_models(library.models, cfg.reach)
    y = _min_jerk(START, ENDS['mid'], 10, 50, 10, np.random.default_rng(4), 0.003)
    for t in range(y.shape[0]):
        rec.assimilate(y[t], 1.0 / RATE)
        y0 = y[:min(3, t + 1)].mean(0)
        win = y[max(3, t - 3):t + 1] if t >= 3 else y[t:t + 1]
        yy = win.mean(0)
        # arrived: moved > 10 cm and slower than 8 cm/s over the window
        arrived = (len(win) >= 2 and np.linalg.norm(yy - y0) > cfg.arrived_distance_m
                   and np.linalg.norm(win[-1] - win[0]) * RATE / (len(win) - 1)
                   < cfg.arrived_speed_mps)
        s = np.log(np.array(cfg.prior)) + lik.log_likelihood(yy, y0, arrived)
        want = np.exp(s - s.max())
        np.testing.assert_allclose(rec.probabilities, want / want.sum(), rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize('name', list(ENDS))
def test_recogniser_commits_on_shape_at_any_speed_then_resets(library, name):
    rng = np.random.default_rng(7)
    # pause rule off: n_updates below counts Kalman updates, and the rule skips the samples
    # it holds the phase through (a reach's slow start can be one, test_pause.py)
    rec = Recogniser(library, FilterConfig(pause_hold=False), config=RecognitionConfig())
    commits = []
    for n_move in (25, 60, 120):                 # fast, normal, slow: the same path
        rec.reset()
        end = ENDS[name] + 0.02 * rng.standard_normal(3)
        start = START + 0.03 * rng.standard_normal(3)
        probs, commit = _run(rec, _min_jerk(start, end, 15, n_move, 30, rng, 0.003))
        assert rec.committed_name == name and commit is not None
        assert commit < 15 + n_move              # before the hand arrives
        assert rec.filter is rec.filters[library.index(name)]
        commits.append((commit - 15) / n_move)
        assert rec.filter.n_updates == probs.shape[0]   # the driving filter saw everything
    # committed at a similar fraction of the reach whatever its duration
    assert max(commits) - min(commits) < 0.25
    rec.reset()
    assert rec.committed is None
    np.testing.assert_allclose(rec.probabilities, 1 / 3)


def test_the_still_hand_gives_no_evidence(library):
    rec = Recogniser(library, config=RecognitionConfig())
    rng = np.random.default_rng(9)
    probs, commit = _run(rec, START + 0.003 * rng.standard_normal((60, 3)))
    assert commit is None
    assert probs.max() < 0.9
