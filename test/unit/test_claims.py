"""Every claim's verdict on small synthetic inputs, on both sides of each of its thresholds.

Each test builds the numbers one claim reads (phase statistics, TTC values, hand profiles,
correlation shares), puts them just inside and just outside a threshold, and checks that the
verdict flips and that the failed part names the threshold. Flipping a comparison inside a
claim function makes one of these fail.
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from bip_ros.experiment import claims as C
from bip_ros.experiment.claims import DOES_NOT_HOLD, HOLDS, NOT_TESTABLE, ClaimInputs
from bip_ros.experiment.fair import FAIR_KEYS, fair_comparison
from bip_ros.experiment.interactions import Interaction
from bip_ros.experiment.settings import MOVING, PERIODS, PHASE_TOLERANCE, SIGNIFICANCE
from bip_ros.experiment.statistics import min_mann_whitney_p, ttc_table

PRIOR = 0.2                     # prior phase velocity (1/s)
REST = np.full(3, 1e5)          # rest pressures of a 3-muscle robot (Pa)


def inputs(stats=None, items=(), table=None, corr=None, hands=None) -> ClaimInputs:
    return ClaimInputs(table or {}, stats or {}, list(items), corr or {}, hands or {}, PRIOR,
                       REST)


def group(phase: dict, velocity: dict, n: int = 5, spread: float = 0.0) -> dict:
    """period -> {'phase', 'phase_velocity'} arrays of ``n`` values centred on the given ones."""
    offs = np.linspace(-1, 1, n) * spread
    return {p: {'phase': np.full(n, phase[p]), 'phase_velocity': velocity[p] + offs}
            for p in PERIODS}


def verdict(result, failed=None):
    if failed is None:
        assert result.verdict == HOLDS and result.failed == (), result
    else:
        assert result.verdict == DOES_NOT_HOLD and failed in result.failed, result


# ---------------------------------------------------------------------- 1. phase vs speed
def phase_stats(fast_after=0.95, velocities=(0.1, 0.2, 0.3)):
    phase = {'before': 0.05, 'moving': 0.5, 'after': 0.95}
    out = {}
    for s, v in zip(('slow', 'normal', 'fast'), velocities):
        p = dict(phase, after=fast_after) if s == 'fast' else phase
        out[s] = group(p, {'before': 0.0, 'moving': v, 'after': 0.0})
    return out


@pytest.mark.parametrize('delta, ok', [(PHASE_TOLERANCE - 0.01, True),
                                       (PHASE_TOLERANCE + 0.01, False),
                                       (-PHASE_TOLERANCE - 0.01, False)])
def test_phase_speed_flips_at_the_phase_tolerance(delta, ok):
    r = C.claim_phase_speed(inputs(phase_stats(fast_after=0.95 + delta)))
    verdict(r, None if ok else 'phase_differs')
    assert r.numbers['worst_difference'] == pytest.approx(abs(delta))
    if not ok:
        assert r.labels == {'worst_speed': 'fast', 'worst_period': 'after'}


@pytest.mark.parametrize('velocities', [(0.2, 0.1, 0.3), (0.1, 0.3, 0.2), (0.3, 0.2, 0.1),
                                        (0.2, 0.2, 0.3), (0.1, 0.2, 0.2)])
def test_phase_speed_needs_slow_below_normal_below_fast(velocities):
    verdict(C.claim_phase_speed(inputs(phase_stats(velocities=velocities))),
            'velocity_unordered')
    verdict(C.claim_phase_speed(inputs(phase_stats(velocities=(0.1, 0.2, 0.3)))))


def test_phase_claims_are_not_testable_without_every_speed():
    stats = phase_stats()
    del stats['slow']
    for f in (C.claim_phase_speed, C.claim_velocity_variance):
        assert f(inputs(stats)).verdict == NOT_TESTABLE


# ---------------------------------------------------------------------- 2. velocity spread
@pytest.mark.parametrize('spreads, ok', [((0.01, 0.02, 0.03), True), ((0.02, 0.01, 0.03), False),
                                         ((0.01, 0.03, 0.02), False), ((0.03, 0.02, 0.01), False),
                                         ((0.02, 0.02, 0.03), False)])
def test_velocity_variance_needs_the_spread_ordered_by_speed(spreads, ok):
    stats = {s: group({p: 0.5 for p in PERIODS}, {p: v for p in PERIODS}, spread=sp)
             for s, v, sp in zip(('slow', 'normal', 'fast'), (0.1, 0.2, 0.3), spreads)}
    r = C.claim_velocity_variance(inputs(stats))
    verdict(r, None if ok else 'spread_unordered')
    assert r.numbers['std.slow'] < r.numbers['std.fast'] or not ok


@pytest.mark.parametrize('n, warned', [(2, True), (16, False)])
def test_velocity_variance_says_when_too_few_interactions_test_it(n, warned):
    from bip_ros.experiment.evidence import evidence
    stats = {s: group({p: 0.5 for p in PERIODS}, {p: v for p in PERIODS}, n=n, spread=sp)
             for s, v, sp in zip(('slow', 'normal', 'fast'), (0.1, 0.2, 0.3), (0.02, 0.01, 0.03))}
    r = C.claim_velocity_variance(inputs(stats))
    verdict(r, 'spread_unordered')              # the verdict is the criterion's, whatever n
    assert r.numbers['n.fast'] == n
    assert ('Only 2 interactions per speed' in evidence(r)) is warned


# ---------------------------------------------------------------------- 3. no movement
def _bip(speed, reference=None, kind='bip', **rec):
    return Interaction(kind, f'BIP ({speed})', speed, 'P01', False,
                       SimpleNamespace(reference=reference, info=rec.get('info', {})))


def no_movement(final_velocity=0.01, final_phase=0.1, dev_none=5e3, dev_normal=1e5):
    stats = {'none': group({'before': 0.0, 'moving': 0.05, 'after': final_phase},
                           {'before': 0.0, 'moving': 0.0, 'after': final_velocity}),
             'normal': group({'before': 0.05, 'moving': 0.5, 'after': 0.95},
                             {'before': 0.0, 'moving': 0.2, 'after': 0.0})}
    items = [_bip('none', np.vstack([REST, REST + [dev_none, 0, 0]])),
             _bip('normal', np.vstack([REST, REST - [0, dev_normal, 0]]))]
    return inputs(stats, items)


@pytest.mark.parametrize('kwargs, failed', [
    ({}, None),
    ({'final_velocity': 0.099 * PRIOR}, None),
    ({'final_velocity': 0.101 * PRIOR}, 'phase_runs'),
    ({'final_phase': 0.05 + PHASE_TOLERANCE - 0.01}, None),
    ({'final_phase': 0.05 + PHASE_TOLERANCE + 0.01}, 'phase_runs'),
    ({'dev_none': 0.099e5}, None),
    ({'dev_none': 0.101e5}, 'robot_moves'),
])
def test_no_movement_flips_at_each_threshold(kwargs, failed):
    verdict(C.claim_no_movement(no_movement(**kwargs)), failed)


def test_no_movement_is_not_testable_without_still_partners():
    d = no_movement()
    assert C.claim_no_movement(inputs(d.stats, d.items[1:])).verdict == NOT_TESTABLE


# ---------------------------------------------------------------------- 4. pause
def pause(pause_velocity=0.02, moving_velocity=0.15, after=0.95):
    stats = {'pause': group({'before': 0.02, 'moving': 0.5, 'after': after},
                            {'before': pause_velocity, 'moving': moving_velocity, 'after': 0.0}),
             'normal': group({'before': 0.05, 'moving': 0.5, 'after': 0.95},
                             {'before': 0.0, 'moving': 0.2, 'after': 0.0})}
    return inputs(stats, [_bip('normal', kind='pause', info={'pause_s': '2'})])


@pytest.mark.parametrize('kwargs, failed', [
    ({}, None),
    ({'pause_velocity': 0.24 * PRIOR}, None),
    ({'pause_velocity': 0.26 * PRIOR}, 'velocity_not_reduced'),
    ({'after': 0.95 - PHASE_TOLERANCE + 0.01}, None),
    ({'after': 0.95 - PHASE_TOLERANCE - 0.01}, 'not_recovered'),
    ({'after': 0.95 + PHASE_TOLERANCE + 0.01}, 'not_recovered'),
    ({'pause_velocity': 0.01, 'moving_velocity': 0.009}, 'not_recovered'),
])
def test_pause_flips_at_each_threshold(kwargs, failed):
    r = C.claim_pause(pause(**kwargs))
    verdict(r, failed)
    assert r.numbers['pause_s'] == 2.0


# ---------------------------------------------------------------------- 5-7. TTC
def ttc_items(bip: dict, static: dict, trained_every: int = 2) -> list[Interaction]:
    """Interactions with the given TTC values per row; every ``trained_every``-th is T."""
    out = []
    for row, values in [*bip.items(), *static.items()]:
        kind = 'bip' if row.startswith('BIP') else 'static'
        for i, v in enumerate(values):
            out.append(Interaction(kind, row, 'normal', f'P{i:02d}', i % trained_every == 0,
                                   None, ttc=float(v)))
    return out


def ttc_inputs(normal, static1, others=0.6, fast=None, slow=None):
    n = len(normal)
    bip = {'BIP (fast)': fast if fast is not None else normal,
           'BIP (normal)': normal, 'BIP (slow)': slow if slow is not None else np.full(n, 0.5)}
    static = {'Static (1)': static1, **{f'Static ({k})': np.full(n, others) + 0.01 * np.arange(n)
                                        for k in (2, 3, 4)}}
    return inputs(table=ttc_table(ttc_items(bip, static)))


LOW = 0.2 + 0.01 * np.arange(12)             # every value below every value of HIGH
HIGH = 0.4 + 0.01 * np.arange(12)


@pytest.mark.parametrize('claim', [C.claim_ttc_new, C.claim_ttc_all])
def test_ttc_holds_when_bip_is_lower_and_significant(claim):
    r = claim(ttc_inputs(LOW, HIGH))
    verdict(r)
    assert r.numbers['p_normal_vs_best_static'] < SIGNIFICANCE
    assert r.labels['best_static'] == 'Static (1)'


@pytest.mark.parametrize('claim', [C.claim_ttc_new, C.claim_ttc_all])
def test_ttc_fails_when_a_static_row_is_lower(claim):
    r = claim(ttc_inputs(HIGH, LOW, fast=HIGH))
    verdict(r, 'normal_not_below')
    assert 'static_best' in r.failed


@pytest.mark.parametrize('claim', [C.claim_ttc_new, C.claim_ttc_all])
def test_ttc_with_a_lower_mean_but_p_above_the_significance_does_not_hold(claim):
    rng = np.random.default_rng(3)
    a = 0.4 + 0.05 * rng.standard_normal(12)
    b = a[::-1] + 0.01                       # the same spread, mean 0.01 higher
    r = claim(ttc_inputs(a, b))
    assert r.numbers['p_normal_vs_best_static'] >= SIGNIFICANCE
    assert r.numbers['mean.BIP (normal)'] < r.numbers['mean.Static (1)']
    verdict(r, 'not_significant')


def test_ttc_too_few_interactions_for_the_test_is_not_testable():
    assert min_mann_whitney_p(1, 1) == 0.5 and min_mann_whitney_p(3, 4) == pytest.approx(1 / 35)
    assert min_mann_whitney_p(0, 5) == 1.0
    r = C.claim_ttc_all(ttc_inputs(LOW[:2], HIGH[:2]))        # best possible p = 1/6
    assert r.verdict == NOT_TESTABLE and 'too few' in r.reason
    assert C.claim_ttc_all(ttc_inputs(LOW[:4], HIGH[:4])).verdict == HOLDS   # p = 1/70


def test_ttc_new_reads_only_the_new_participants():
    # trained participants (even index) reversed: All is mixed, NT is clear-cut
    normal, static1 = LOW.copy(), HIGH.copy()
    normal[::2], static1[::2] = HIGH[::2] + 0.5, LOW[::2]
    d = ttc_inputs(normal, static1, others=0.9)
    verdict(C.claim_ttc_new(d))
    assert C.claim_ttc_all(d).verdict == DOES_NOT_HOLD


@pytest.mark.parametrize('static_spread, bip_spread, ok', [(0.01, 0.05, True), (0.05, 0.01, False),
                                                           (0.03, 0.03, False)])
def test_ttc_variance_needs_the_static_spread_smaller(static_spread, bip_spread, ok):
    z = np.linspace(-1, 1, 8)
    bip = {f'BIP ({s})': 0.3 + bip_spread * z for s in MOVING}
    static = {f'Static ({k})': 0.5 + static_spread * z for k in range(1, 5)}
    r = C.claim_ttc_variance(inputs(table=ttc_table(ttc_items(bip, static))))
    verdict(r, None if ok else 'static_not_smaller')
    assert (r.numbers['static_variance'] < r.numbers['bip_variance']) == ok


def test_ttc_variance_ignores_rows_without_a_variance():
    # one interaction per BIP row: statistics.variance gives 0, which is no spread at all
    bip = {f'BIP ({s})': [0.3] for s in MOVING}
    static = {f'Static ({k})': [0.5, 0.6] for k in range(1, 5)}
    r = C.claim_ttc_variance(inputs(table=ttc_table(ttc_items(bip, static))))
    assert r.verdict == NOT_TESTABLE


# ---------------------------------------------------------------------- 8. hand peak
def hands(peak_bip, peak_static):
    t = np.arange(0, 10, 0.1)
    bell = lambda c: np.exp(-((t - c) / 0.5) ** 2)  # noqa: E731
    return {'BIP': {'t': t, 'speed_mean': bell(peak_bip)},
            'Static': {'t': t, 'speed_mean': bell(peak_static)}}


@pytest.mark.parametrize('peaks, ok', [((1.0, 2.5), True), ((2.5, 1.0), False),
                                       ((1.5, 1.5), False), ((1.5, 1.6), True)])
def test_moves_earlier_needs_the_bip_peak_first(peaks, ok):
    r = C.claim_moves_earlier(inputs(hands=hands(*peaks)))
    verdict(r, None if ok else 'not_earlier')
    assert r.numbers['peak_bip_s'] == pytest.approx(peaks[0])


def test_moves_earlier_is_not_testable_without_both_scenarios():
    h = hands(1.0, 2.0)
    del h['Static']
    assert C.claim_moves_earlier(inputs(hands=h)).verdict == NOT_TESTABLE


# ---------------------------------------------------------------------- 9-10. correlations
@pytest.mark.parametrize('bip, static, ok', [(0.91, 0.09, True), (0.89, 0.0, False),
                                             (1.0, 0.11, False), (0.9, 0.05, False)])
def test_correlations_flip_at_both_shares(bip, static, ok):
    corr = {'bip_frac_trained_corr': bip, 'static_frac_unactuated_corr': static,
            'static_frac_actuated_corr': 0.9}
    verdict(C.claim_correlations(inputs(corr=corr)), None if ok else 'shares')


def histogram_corr(static, bip):
    return {'muscle_name': 'm1', 'hist_static': np.asarray(static, float),
            'hist_bip': np.asarray(bip, float), 'hist_bip_moving': np.asarray(bip, float),
            'muscle_static_constant': 3, 'n_static_total': 4}


def _values(*spans):
    """``n`` values evenly inside each ``(lo, hi, n)`` span."""
    return np.concatenate([np.linspace(lo, hi, n + 2)[1:-1] for lo, hi, n in spans])


CENTRED = _values((-0.5, 0.5, 100))
BIMODAL = _values((-1.0, -0.8, 40), (-0.8, -0.4, 10), (-0.4, 0.4, 20), (0.4, 0.8, 10),
                  (0.8, 1.0, 40))


@pytest.mark.parametrize('static, bip, failed', [
    (CENTRED, BIMODAL, None),
    (CENTRED + 0.25, BIMODAL, 'static_not_centred'),                        # |mean| >= 0.2
    (np.r_[CENTRED, np.full(3, 0.9), np.full(3, -0.9)], BIMODAL, 'static_not_centred'),  # 5.7 %
    (np.r_[CENTRED, np.full(2, 0.9), np.full(2, -0.9)], BIMODAL, None),    # < 5 % beyond 0.8
    (CENTRED, _values((-0.4, 0.4, 100)), 'bip_not_bimodal'),               # unimodal at 0
    (CENTRED, _values((-0.4, 0.4, 60), (0.8, 1.0, 40)), 'bip_not_bimodal'),  # one end only
    (CENTRED, _values((-1.0, -0.8, 10), (-0.8, -0.4, 40), (0.4, 0.8, 40), (0.8, 1.0, 10)),
     'bip_not_bimodal'),                                                   # shoulders denser
    (CENTRED, _values((-1.0, -0.8, 2), (-0.4, 0.4, 196), (0.8, 1.0, 2)), 'bip_not_bimodal'),
    # peaks at both ends, but the ends hold 2 %: < 3x the (1 % minimum) static share
])
def test_histogram_flips_at_each_threshold(static, bip, failed):
    r = C.claim_histogram(inputs(corr=histogram_corr(static, bip)))
    verdict(r, failed)
    assert r.labels['muscle'] == 'm1'


def test_histogram_is_not_testable_without_static_windows():
    r = C.claim_histogram(inputs(corr=histogram_corr([], BIMODAL)))
    assert r.verdict == NOT_TESTABLE and 'm1' in r.reason


# ---------------------------------------------------------------------- marks, fair comparison
def test_by_construction_marks_sit_on_the_claims_the_protocol_builds_in():
    marked = {s.key for s in C.CLAIM_SPECS if s.by_construction}
    assert marked == {'ttc_new', 'ttc_all', 'ttc_variance', 'moves_earlier', 'correlations',
                      'histogram'}
    assert C.CLAIM_SPECS[7].by_construction.startswith('yes')
    for key in ('correlations', 'histogram'):
        assert C._SPEC[key].by_construction.startswith('static half')
    # the mark travels on the result, whatever the verdict
    assert C.claim_moves_earlier(inputs(hands=hands(1, 2))).by_construction.startswith('yes')
    assert C.claim_moves_earlier(inputs(hands={})).by_construction.startswith('yes')
    assert C.claim_phase_speed(inputs(phase_stats())).by_construction == ''


def _rec(onset: float, n: int = 300):
    """A fake recording: the hand moves 0.3 m in 1 s from ``onset``; pressures stay at rest."""
    t = np.arange(n) / 30.0
    s = np.clip((t - onset), 0, 1)
    x = 0.3 * (10 * s**3 - 15 * s**4 + 6 * s**5)
    hand = np.column_stack([x, np.zeros(n), np.zeros(n)])
    st_t = np.arange(1000) / 100.0
    return SimpleNamespace(hand=hand, hand_t=t, state_t=st_t, state=np.tile(REST, (1000, 1)))


def test_fair_comparison_gives_equal_hands_an_equal_peak():
    onsets = (0.3, 0.35, 0.25, 0.4)
    bip = [Interaction('bip', 'BIP (normal)', 'normal', f'P{i}', i < 2, _rec(o), ttc=0.2 + i / 100)
           for i, o in enumerate(onsets)]
    late = [Interaction('static', 'Static (1)', 'normal', f'P{i}', i < 2, _rec(o + 1.0), ttc=0.4)
            for i, o in enumerate(onsets)]
    lead = [Interaction('static', 'Static (1)', 'normal', f'P{i}', i < 2, _rec(o),
                        ttc=0.2 + i / 100) for i, o in enumerate(onsets)]
    original = [C.claim_moves_earlier(inputs(hands=hands(1, 2)))]
    original += [C.claim_ttc_new(ttc_inputs(LOW, HIGH)), C.claim_ttc_all(ttc_inputs(LOW, HIGH)),
                 C.claim_ttc_variance(ttc_inputs(LOW, HIGH))]
    fair = fair_comparison(bip, lead, original, PRIOR, REST)
    assert [c.key for c in fair.claims] == list(FAIR_KEYS) == [c.key for c in fair.original]
    got = {c.key: c for c in fair.claims}
    assert got['moves_earlier'].verdict == DOES_NOT_HOLD
    assert got['moves_earlier'].numbers['peak_bip_s'] == got['moves_earlier'].numbers[
        'peak_static_s']
    assert all(c.by_construction for c in fair.claims)
    assert fair.robot_reaches_threshold == {'BIP': 0.0, 'Static': 0.0}
    # with following (late) static partners the same BIP hands peak first
    assert fair_comparison(bip, late, original, PRIOR, REST).claims[3].verdict == HOLDS
