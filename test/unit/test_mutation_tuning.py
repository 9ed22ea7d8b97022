"""Noise chosen by cross-validation (bip_ros.core.tuning): behaviours that mutation testing
found unpinned, each against a slow, obviously-correct reference written here.

The reference scorer runs the filter one sample at a time and scores the controlled DoFs at
``metrics.checkpoint_counts`` (the evaluate convention) as the module doc defines ``ctl`` and
``loglik``; the reference folds are built from ``make_folds`` (pinned by hand first) and
``BipModel.train`` directly.
"""
import math
from dataclasses import replace

import numpy as np
import pytest

from bip_ros.core import tuning
from bip_ros.core.filter import BipFilter
from bip_ros.core.filter_config import FilterConfig
from bip_ros.core.metrics import checkpoint_counts
from bip_ros.core.model import BipModel, ModelError
from bip_ros.core.synthetic import make_demos
from bip_ros.core.tuning import Candidate, TuningConfig, make_folds, observed_groups, train_tuned

SMALL = TuningConfig(noise_scales=(1.0, 30.0), phase_accel_noises=(1e-4, 1e-2),
                     max_eval_per_fold=2, n_folds=4, seed=3)
NB = 6


def assert_bar(err: str) -> None:
    """The cross-validation progress bar as tqdm draws it on stderr, cleared when done."""
    assert err.startswith('\rcross-validating noise:   0%|'), err
    assert '?candidate/s]' in err and '\n' not in err and err.endswith('\r'), err


@pytest.fixture(scope='module')
def demos():
    return [np.asarray(d) for d in make_demos(n_demos=9, n_obs=2, n_ctl=2, seed=3,
                                              base_len=40)[0]]


# ------------------------------------------------------------------------------- references
def ref_score(model, demo, dt):
    """(ctl, loglik per step) of one held-out demonstration, by the module doc's definition."""
    f = BipFilter(model, FilterConfig(stillness_false_alarm=0.0))
    obs, ctl = model.observed_idx, model.controlled_idx
    T = demo.shape[0]
    marks = sorted(set(checkpoint_counts(T)))
    errs, ll = [], []
    for k in range(T):
        f.assimilate(demo[k, obs], 0.0 if k == 0 else dt)
        ll.append(f.last_log_likelihood)
        n = k + 1
        if n in marks:
            if n < T:
                pred, truth = f.rollout(n_samples=T - n).controlled, demo[n:, ctl]
            else:
                pred, truth = f.state_at_phase()[0][None, :], demo[-1:, ctl]
            errs.append(np.mean(((pred - truth) / model.scale[ctl]) ** 2))
    return float(np.mean(errs)) + (1.0 - f.phase) ** 2, float(np.sum(ll)) / T


def ref_noise(model, resid, groups, cand):
    nv = model.noise_var.copy()
    for g, idx in groups.items():
        for i in idx:
            nv[i] = resid[i] * cand.scales[g]
    return replace(model, noise_var=nv, phase_accel_noise=cand.phase_accel_noise)


def ref_folds(demos, observed, cfg, participants=None, **kw):
    """(model without the held-out, its residual variance, scored held-out demos) per fold."""
    sets, _ = make_folds(len(demos), participants, cfg.n_folds, cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    out = []
    for held in sets:
        keep = [i for i in range(len(demos)) if i not in set(held.tolist())]
        if len(held) > cfg.max_eval_per_fold:
            held = np.sort(rng.choice(held, cfg.max_eval_per_fold, replace=False))
        m = BipModel.train([demos[i] for i in keep], observed, noise_inflation=1.0, **kw)
        out.append((m, m.noise_var.copy(), [demos[i] for i in held]))
    return out


def ref_cv(folds, groups, cand):
    ctl, ll = [], []
    for m, resid, held in folds:
        mm = ref_noise(m, resid, groups, cand)
        for d in held:
            c, l_ = ref_score(mm, d, 1.0 / mm.sample_rate_hz)
            ctl.append(c)
            ll.append(l_)
    return float(np.mean(ctl)), float(np.mean(ll))


# ----------------------------------------------------------------------------- folds, groups
def test_two_participants_are_left_out_one_at_a_time():
    folds, how = make_folds(4, ['b', 'a', 'b', 'a'], 5, 0)
    assert how == 'leave-one-participant-out (2 participants)'
    assert [f.tolist() for f in folds] == [[1, 3], [0, 2]]


@pytest.mark.parametrize('n, n_folds, seed, k', [(3, 5, 0, 3), (10, 1, 4, 2), (10, 4, 7, 4),
                                                 (2, 2, 1, 2)])
def test_k_fold_is_the_seeded_permutation_dealt_round_robin(n, n_folds, seed, k):
    folds, how = make_folds(n, None, n_folds, seed)
    assert how == f'{k}-fold (seed {seed})'
    perm = np.random.default_rng(seed).permutation(n)
    assert [f.tolist() for f in folds] == [sorted(perm[i::k].tolist()) for i in range(k)]
    one_id, _ = make_folds(n, ['p'] * n, n_folds, seed)
    assert [f.tolist() for f in one_id] == [f.tolist() for f in folds]


def test_groups_hold_python_ints_in_observed_order():
    g = observed_groups(['m', 'Pa', 'm', ''], np.array([3, 2, 0]))
    assert g == {'observed': [3], 'm': [2, 0]}
    assert all(type(i) is int for idx in g.values() for i in idx)


def test_candidate_label_and_record():
    c = Candidate({'m': 3.0, 'rad': 0.5}, 1e-3, ctl=0.25, loglik=-1.5)
    assert c.label() == 'R mx3 radx0.5, q 0.001'
    d = c.to_dict()
    assert d == {'scales': {'m': 3.0, 'rad': 0.5}, 'phase_accel_noise': 1e-3, 'ctl': 0.25,
                 'loglik': -1.5}
    d['scales']['m'] = 9.0
    assert c.scales['m'] == 3.0                      # a copy
    fresh = Candidate({'m': 1.0}, 1e-4)
    assert math.isnan(fresh.ctl) and math.isnan(fresh.loglik)


def test_default_tuning_config():
    cfg = TuningConfig()
    assert cfg.noise_scales == (1.0, 3.0, 10.0, 30.0, 100.0)
    assert cfg.phase_accel_noises == (1e-4, 1e-3, 1e-2)
    assert (cfg.n_folds, cfg.max_eval_per_fold, cfg.seed, cfg.tie_rel) == (5, 12, 0, 0.02)


# ----------------------------------------------------------------------------- the choice
def same_choice(rec: dict, best: Candidate) -> None:
    assert rec['scales'] == best.scales and rec['phase_accel_noise'] == best.phase_accel_noise
    assert (rec['ctl'], rec['loglik']) == pytest.approx((best.ctl, best.loglik), rel=1e-10)


def cands(*pairs):
    return [Candidate({'g': float(i)}, 1e-3, ctl=c, loglik=ll) for i, (c, ll) in enumerate(pairs)]


def test_best_is_the_smallest_ctl_ties_broken_by_loglik():
    cs = cands((1.0, -5.0), (1.019, -1.0), (1.03, 9.0), (0.999, -9.0))
    # floor 0.999: ties up to 0.999 * 1.02 = 1.01898: 1.019 is just out
    assert tuning._best(cs, 0.02) is cs[0]
    assert tuning._best(cs, 0.021) is cs[1]
    assert tuning._best(cs, 0.0) is cs[3]
    exact = cands((2.0, 0.0), (2.0 * 1.02, 1.0))
    assert tuning._best(exact, 0.02) is exact[1]      # at the tie bound: still a tie
    with_nan = cands((math.nan, 99.0), (3.0, -1.0), (math.inf, 99.0))
    assert tuning._best(with_nan, 0.02) is with_nan[1]


def test_best_of_nothing_scored_is_an_error():
    with pytest.raises(ModelError, match=r'^cross-validation scored no candidate \(the filter '
                                         r'failed on all\)$'):
        tuning._best(cands((math.nan, 0.0), (math.inf, 1.0)), 0.02)


def test_grid_full_one_group_and_coordinates():
    cfg = TuningConfig(noise_scales=(1.0, 2.0), phase_accel_noises=(1e-4, 1e-3, 1e-2))
    one = tuning._grid({'m': [0, 1]}, cfg, None, None)
    assert [(c.scales, c.phase_accel_noise) for c in one] == [
        ({'m': s}, q) for s in (1.0, 2.0) for q in (1e-4, 1e-3, 1e-2)]
    assert [(c.scales, c.phase_accel_noise) for c in tuning._grid({'m': [0]}, cfg, 5.0, None)] \
        == [({'m': 5.0}, q) for q in (1e-4, 1e-3, 1e-2)]
    assert [(c.scales, c.phase_accel_noise) for c in tuning._grid({'m': [0]}, cfg, None, 7.0)] \
        == [({'m': s}, 7.0) for s in (1.0, 2.0)]
    two = {'m': [0], 'rad': [1]}
    start = Candidate({'m': 3.0, 'rad': 4.0}, 0.5)
    full = tuning._grid(two, cfg, None, None)
    assert len(full) == 6 and full[0].scales == {'m': 1.0, 'rad': 1.0}
    assert [(c.scales, c.phase_accel_noise) for c in tuning._grid(two, cfg, None, None, start,
                                                                  'q')] == \
        [({'m': 3.0, 'rad': 4.0}, q) for q in (1e-4, 1e-3, 1e-2)]
    assert [(c.scales, c.phase_accel_noise) for c in tuning._grid(two, cfg, None, None, start,
                                                                  'rad')] == \
        [({'m': 3.0, 'rad': s}, 0.5) for s in (1.0, 2.0)]
    q_only = tuning._grid(two, cfg, None, None, start, 'q')
    q_only[0].scales['m'] = 99.0
    assert start.scales['m'] == 3.0                  # the start is copied


def test_with_noise_sets_each_group_and_leaves_the_rest(demos):
    m = BipModel.train(demos, slice(0, 2), n_basis=NB, noise_inflation=1.0)
    resid = m.noise_var * 2.0
    before = m.noise_var.copy()
    out = tuning._with_noise(m, resid, {'a': [0], 'b': [1]},
                             Candidate({'a': 3.0, 'b': 7.0}, 0.004))
    assert out.noise_var[0] == resid[0] * 3.0 and out.noise_var[1] == resid[1] * 7.0
    assert np.array_equal(out.noise_var[2:], before[2:])
    assert out.phase_accel_noise == 0.004
    assert np.array_equal(m.noise_var, before)       # the input model is untouched


# ------------------------------------------------------------------------------- scoring
def test_score_demo_is_the_documented_ctl_and_loglik(demos):
    m = BipModel.train(demos[:6], slice(0, 2), n_basis=NB)
    for demo in (demos[7], demos[8][:40], demos[8][:3]):      # T = 40: checkpoints at c T
        got = tuning._score_demo(m, demo, 1.0 / 30.0)
        want = ref_score(m, demo, 1.0 / 30.0)
        assert got == pytest.approx(want, rel=1e-10, abs=1e-12)
    slow = tuning._score_demo(m, demos[7], 1.0 / 60.0)
    assert slow != pytest.approx(tuning._score_demo(m, demos[7], 1.0 / 30.0), rel=1e-6)


def test_cross_validate_pools_every_held_out_demo(demos, capsys):
    folds = ref_folds(demos, slice(0, 2), SMALL, n_basis=NB)
    folds[0] = (folds[0][0], folds[0][1], folds[0][2][:1])    # unequal folds: pooled, not per fold
    groups = {'observed': [0, 1]}
    cs = [Candidate({'observed': 2.0}, 1e-3), Candidate({'observed': 20.0}, 1e-2)]
    tuning.cross_validate(folds, groups, cs, progress=False)
    for c in cs:
        assert (c.ctl, c.loglik) == pytest.approx(ref_cv(folds, groups, c), rel=1e-10)
    assert capsys.readouterr().err == ''
    tuning.cross_validate(folds, groups, cs[:2])               # no bar by default
    assert capsys.readouterr().err == ''
    tuning.cross_validate(folds, groups, [Candidate({'observed': 2.0}, 1e-3)], progress=True)
    assert capsys.readouterr().err == ''                      # one candidate: no bar
    tuning.cross_validate(folds, groups, cs, progress=True)
    assert_bar(capsys.readouterr().err)


# ---------------------------------------------------------------------------- train_tuned
def test_train_tuned_scores_are_the_reference_cross_validation(demos):
    lines = []
    m = train_tuned(demos, slice(0, 2), tuning=SMALL, log=lines.append, n_basis=NB)
    folds = ref_folds(demos, slice(0, 2), SMALL, n_basis=NB)
    groups = {'observed': [0, 1]}
    rec = m.noise_tuning
    want = [Candidate({'observed': s}, q) for s in SMALL.noise_scales
            for q in SMALL.phase_accel_noises]
    assert [(c['scales'], c['phase_accel_noise']) for c in rec['candidates']] == \
        [(c.scales, c.phase_accel_noise) for c in want]
    for got, c in zip(rec['candidates'], want):
        c.ctl, c.loglik = ref_cv(folds, groups, c)
        assert (got['ctl'], got['loglik']) == pytest.approx((c.ctl, c.loglik), rel=1e-10)
    best = tuning._best(want, SMALL.tie_rel)
    same_choice(rec['chosen'], best)
    assert rec['folds'] == '4-fold (seed 3)'
    assert rec['groups'] == {'observed': ['dof0', 'dof1']}
    assert rec['criterion'] == ('min ctl (controlled-DoF scaled MSE at 25/50/75/100 % + '
                                'end-phase error^2), ties within 0.02 by max loglik')
    full = BipModel.train(demos, slice(0, 2), n_basis=NB, noise_inflation=1.0)
    s = best.scales['observed']
    np.testing.assert_array_equal(m.noise_var, np.concatenate([full.noise_var[:2] * s,
                                                               full.noise_var[2:] * 25.0]))
    assert m.phase_accel_noise == best.phase_accel_noise
    assert m.training['noise_inflation'] is None
    n_scored = sum(len(f[2]) for f in folds)
    assert lines[0] == (f'noise by cross-validation, 4-fold (seed 3), {n_scored} held-out '
                        'demonstrations scored per candidate')
    assert lines[1] == f'  {"candidate":<34} {"ctl error":>10} {"loglik/step":>12}'
    assert lines[2:6] == [f'  {c.label():<34} {c.ctl:10.4f} {c.loglik:12.3f}'
                          + ('  <- chosen' if c.label() == best.label() else '') for c in want]
    assert lines[6] == (f'chose {best.label()}: smallest controlled-DoF error (ties within 2% '
                        'broken by the observed log-likelihood)')
    assert len(lines) == 7


def test_train_tuned_leaves_one_participant_out(demos, capsys):
    # a fold of exactly max_eval_per_fold demos is scored whole and draws nothing from the
    # seeded pick of the larger folds after it
    parts = ['a', 'b', 'a', 'b', 'b', 'c', 'c', 'c', 'c']
    cfg = replace(SMALL, phase_accel_noises=(1e-3,), max_eval_per_fold=2)
    m = train_tuned(demos, slice(0, 2), participants=parts, tuning=cfg, n_basis=NB)
    assert capsys.readouterr().err == ''                  # no progress bar unless asked
    assert m.noise_tuning['folds'] == 'leave-one-participant-out (3 participants)'
    folds = ref_folds(demos, slice(0, 2), cfg, participants=parts, n_basis=NB)
    for got in m.noise_tuning['candidates']:
        c = Candidate(dict(got['scales']), got['phase_accel_noise'])
        assert got['ctl'] == pytest.approx(ref_cv(folds, {'observed': [0, 1]}, c)[0], rel=1e-10)


def test_fixed_noise_scales_every_observed_and_controlled_dof(demos):
    m = train_tuned(demos, slice(0, 2), tuning=SMALL, n_basis=NB, noise_inflation=4.0,
                    phase_accel_noise=0.0)
    full = BipModel.train(demos, slice(0, 2), n_basis=NB, noise_inflation=1.0)
    np.testing.assert_allclose(m.noise_var, full.noise_var * 4.0, rtol=1e-12)
    assert m.phase_accel_noise == 0.0 and m.noise_tuning['candidates'] == []
    assert m.noise_tuning['chosen']['scales'] == {'observed': 4.0}
    assert m.training['noise_inflation'] == 4.0
    searched = train_tuned(demos, slice(0, 2), tuning=SMALL, n_basis=NB, noise_inflation=4.0,
                           phase_accel_noise=-1.0)           # negative: search the phase noise
    assert [c['phase_accel_noise'] for c in searched.noise_tuning['candidates']] == [1e-4, 1e-2]


def test_one_demonstration_is_refused(demos):
    with pytest.raises(ModelError, match=r'^choosing the noise by cross-validation needs at '
                                         r'least 2 demonstrations \(give --noise-inflation and '
                                         r'--phase-accel-noise\)$'):
        train_tuned(demos[:1], slice(0, 2), tuning=SMALL, n_basis=NB)


def test_two_groups_are_searched_one_coordinate_at_a_time():
    demos = [np.asarray(d) for d in make_demos(n_demos=6, n_obs=2, n_ctl=1, seed=8,
                                               base_len=30)[0]]
    cfg = TuningConfig(noise_scales=(1.0, 30.0), phase_accel_noises=(1e-4, 1e-2),
                       max_eval_per_fold=1, n_folds=2, seed=1)
    units = ['m', 'rad', 'Pa']
    lines = []
    m = train_tuned(demos, [0, 1], tuning=cfg, n_basis=NB, units=units, log=lines.append)
    groups = {'m': [0], 'rad': [1]}
    folds = ref_folds(demos, [0, 1], cfg, n_basis=NB, units=units)
    tried = m.noise_tuning['candidates']
    assert len(tried) == 2 * (2 + 2 + 2)
    best = Candidate({'m': 30.0, 'rad': 30.0}, 1e-2)        # the grid's middle
    k = 0
    for _ in range(2):
        for vary in ('q', 'm', 'rad'):
            round_ = tuning._grid(groups, cfg, None, None, best, vary)
            for c in round_:
                assert (tried[k]['scales'], tried[k]['phase_accel_noise']) == \
                    (c.scales, c.phase_accel_noise)
                c.ctl, c.loglik = ref_cv(folds, groups, c)
                assert tried[k]['ctl'] == pytest.approx(c.ctl, rel=1e-10)
                k += 1
            best = tuning._best(round_, cfg.tie_rel)
    same_choice(m.noise_tuning['chosen'], best)
    assert m.noise_tuning['groups'] == {'m': ['dof0'], 'rad': ['dof1']}
    full = BipModel.train(demos, [0, 1], n_basis=NB, units=units, noise_inflation=1.0)
    np.testing.assert_allclose(m.noise_var[:2], full.noise_var[:2] * [best.scales['m'],
                                                                       best.scales['rad']])
    assert sum('<- chosen' in line for line in lines) == 1


def test_two_groups_with_a_fixed_scale_search_only_the_phase_noise():
    demos = [np.asarray(d) for d in make_demos(n_demos=4, n_obs=2, n_ctl=1, seed=8,
                                               base_len=30)[0]]
    cfg = TuningConfig(noise_scales=(1.0, 30.0), phase_accel_noises=(1e-4, 1e-3, 1e-2),
                       max_eval_per_fold=1, n_folds=2, seed=1)
    m = train_tuned(demos, [0, 1], tuning=cfg, n_basis=NB, units=['m', 'rad', 'Pa'],
                    noise_inflation=5.0)
    tried = m.noise_tuning['candidates']
    assert [c['scales'] for c in tried] == [{'m': 5.0, 'rad': 5.0}] * 6
    assert [c['phase_accel_noise'] for c in tried] == [1e-4, 1e-3, 1e-2] * 2
    fixed_q = train_tuned(demos, [0, 1], tuning=cfg, n_basis=NB, units=['m', 'rad', 'Pa'],
                          phase_accel_noise=1e-3)
    tried = fixed_q.noise_tuning['candidates']
    assert [c['phase_accel_noise'] for c in tried] == [1e-3] * 8
    assert [c['scales'] for c in tried[:2]] == [{'m': 1.0, 'rad': 30.0}, {'m': 30.0, 'rad': 30.0}]


def test_two_demonstrations_are_enough(demos):
    m = train_tuned(demos[:2], slice(0, 2), tuning=replace(SMALL, phase_accel_noises=(1e-3,)),
                    n_basis=NB)
    assert m.noise_tuning['folds'] == '2-fold (seed 3)' and len(m.noise_tuning['candidates']) == 2
    assert all(np.isfinite(c['ctl']) for c in m.noise_tuning['candidates'])


def test_one_group_with_a_fixed_phase_noise_searches_only_the_scale(demos, capsys):
    m = train_tuned(demos, slice(0, 2), tuning=SMALL, n_basis=NB, phase_accel_noise=5e-3,
                    progress=True)
    tried = m.noise_tuning['candidates']
    assert [(c['scales'], c['phase_accel_noise']) for c in tried] == \
        [({'observed': 1.0}, 5e-3), ({'observed': 30.0}, 5e-3)]
    assert m.phase_accel_noise == 5e-3
    assert_bar(capsys.readouterr().err)


def test_two_groups_with_a_fixed_phase_noise_off_the_grid_keep_it(capsys):
    demos = [np.asarray(d) for d in make_demos(n_demos=4, n_obs=2, n_ctl=1, seed=8,
                                               base_len=30)[0]]
    cfg = TuningConfig(noise_scales=(1.0, 30.0), phase_accel_noises=(1e-4, 1e-2),
                       max_eval_per_fold=1, n_folds=2, seed=1)
    m = train_tuned(demos, [0, 1], tuning=cfg, n_basis=NB, units=['m', 'rad', 'Pa'],
                    phase_accel_noise=5e-3, progress=True)
    assert [c['phase_accel_noise'] for c in m.noise_tuning['candidates']] == [5e-3] * 8
    assert m.phase_accel_noise == 5e-3
    assert_bar(capsys.readouterr().err)
