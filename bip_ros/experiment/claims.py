"""The paper's claims, one function each, checked against the experiment's numbers.

Every function takes the same ``ClaimInputs`` and returns a frozen ``ClaimResult``: the
claim's id, statement and figure, the verdict, the criterion it was judged by, the numbers
it rests on (``numbers``, plus the names they refer to in ``labels``), which parts of the
criterion failed, and ``by_construction``: what of the verdict the simulated protocol builds
in (empty when nothing). The prose the report shows is written from these by
``bip_ros.experiment.evidence``; nothing here formats text.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Callable, Mapping

import numpy as np

from bip_ros.experiment.settings import MOVING, PERIODS, PHASE_TOLERANCE, SIGNIFICANCE
from bip_ros.experiment.statistics import mann_whitney_p, median, min_mann_whitney_p

__all__ = ['HOLDS', 'DOES_NOT_HOLD', 'NOT_TESTABLE', 'VERDICTS', 'ClaimSpec', 'ClaimResult',
           'ClaimInputs', 'CLAIMS', 'CLAIM_SPECS', 'CLAIM_FUNCTIONS', 'evaluate_claims',
           'claim_phase_speed', 'claim_velocity_variance', 'claim_no_movement', 'claim_pause',
           'claim_ttc_new', 'claim_ttc_all', 'claim_ttc_variance', 'claim_moves_earlier',
           'claim_correlations', 'claim_histogram']

HOLDS = 'holds'
DOES_NOT_HOLD = 'does not hold'
NOT_TESTABLE = 'not testable'      # the run lacks the interactions the claim needs
VERDICTS = (HOLDS, DOES_NOT_HOLD, NOT_TESTABLE)


@dataclass(frozen=True)
class ClaimSpec:
    """What the paper claims and how this report judges it."""

    key: str
    statement: str
    figure: str
    criterion: str
    by_construction: str = ''         # what the simulation builds in ('' = nothing)


#: the simulated protocol's timing: leading BIP partners vs following static ones
_LEAD_VS_FOLLOW = ('the simulated BIP partners lead (reach onset = go signal + a 0.2-0.4 s '
                   'reaction delay) while the static partners follow an open-loop robot ramp '
                   'that starts at 1 s and react only once the robot hand has moved 1 cm '
                   '(sim.protocol.OpenLoopPolicy, sim.partner follow mode)')
_NO_PATH = ('the simulated human has no path to the pressures, and a muscle un-actuated in a '
            'static trajectory stays at its rest pressure, so ')

CLAIM_SPECS = (
    ClaimSpec('phase_speed', 'The phase at the end of each period (before move, moving, after '
              'move) is about the same for every speed, while the phase velocity scales with the '
              'speed (slow < normal < fast at the end of the moving period).',
              'phase_periods.png, phase_distributions.png',
              f'median phases of fast and slow within {PHASE_TOLERANCE} of normal at every '
              'period end, and median phase velocity at the end of moving slow < normal < fast'),
    ClaimSpec('velocity_variance', 'Larger phase-velocity estimates have a larger spread '
              '(spread across interactions at the end of the moving period: slow < normal < '
              'fast).', 'phase_distributions.png',
              'std of the phase velocity at the end of moving: slow < normal < fast'),
    ClaimSpec('no_movement', 'With no movement the phase velocity goes to 0, stopping the phase, '
              'and the robot does not engage (only minute pressure changes).',
              'phase_periods.png',
              'final phase velocity < 10 % of the prior, final phase < normal\'s phase before '
              f'moving + {PHASE_TOLERANCE}, largest reference change < 10 % of normal speed\'s'),
    ClaimSpec('pause', 'An artificial pause at the start is recovered from: the phase velocity '
              'is ~0 at the end of the pause and the phase estimates after the move match the '
              'no-pause case.', 'phase_periods.png, phase_distributions.png',
              'phase velocity at the end of the pause < 25 % of the prior, larger at the end of '
              f'moving, and the phases at the end of moving / after within {PHASE_TOLERANCE} of '
              'the no-pause case'),
    ClaimSpec('ttc_new', "BIP's Time-to-Completion is below the static trajectories' for new "
              'participants (NT).', 'ttc.png, Table 1',
              'the smallest NT mean is a BIP row and BIP (normal) is below every static row, '
              f'one-sided Mann-Whitney p < {SIGNIFICANCE} against the best static row',
              'yes, in part or in whole: ' + _LEAD_VS_FOLLOW + ', so the static human finishes '
              'later whatever the robot does; section 6a (fair comparison) gives the static '
              'trajectories leading partners and shows what is left'),
    ClaimSpec('ttc_all', "BIP's mean Time-to-Completion is below the static trajectories' for "
              'all participants (All).', 'ttc.png, Table 1',
              'the smallest All mean is a BIP row and BIP (normal) is below every static row, '
              f'one-sided Mann-Whitney p < {SIGNIFICANCE} against the best static row',
              'yes, in part or in whole: ' + _LEAD_VS_FOLLOW + ', so the static human finishes '
              'later whatever the robot does; section 6a (fair comparison) gives the static '
              'trajectories leading partners and shows what is left'),
    ClaimSpec('ttc_variance', 'The Time-to-Completion variance is smaller for the static '
              'trajectories than for BIP.', 'Table 1',
              'mean TTC variance (All) of the static rows < that of the BIP rows',
              'partly: every static interaction runs the same open-loop 1-4 s robot ramp and '
              'the following simulated human is timed by it, so the static spread is small by '
              'design'),
    ClaimSpec('moves_earlier', 'The human begins moving earlier with BIP than with the static '
              'trajectories (earlier velocity peak).', 'hand_distributions.png',
              'the mean hand speed peaks earlier with BIP than with the static trajectories',
              'yes: ' + _LEAD_VS_FOLLOW + '; nothing BIP does enters the simulated human\'s '
              'onset, so the earlier peak is the protocol\'s, not BIP\'s'),
    ClaimSpec('correlations', 'With BIP every muscle actuated in training correlates with the '
              'hand (|r| > 0.5); in the static scenarios muscles that are not actuated do not.',
              'correlations.png',
              'share of pairs with max |r| > 0.5: BIP (trained muscles) > 0.9 and static '
              '(un-actuated muscles) < 0.1',
              'static half: ' + _NO_PATH + 'its share of correlated pairs is 0 by design; only '
              'the BIP half is a test'),
    ClaimSpec('histogram', 'Sliding-window correlation of a muscle that is un-actuated in the '
              'static scenarios with hand y: about Gaussian around 0 for static, bimodal at -1 '
              'and +1 for BIP.', 'correlation_histogram.png',
              'static: |mean r| < 0.2 and < 5 % beyond 0.8; BIP: at each end the [0.8, 1] bin is '
              'denser than (0.4, 0.8) and the ends hold > 3x the static share (min 1 %)',
              'static half: ' + _NO_PATH + 'the static histogram correlates sensor noise with '
              'tracking noise and is centred at 0 by design; only the BIP half is a test'),
)

#: ``(key, statement, figure)`` per claim, in report order
CLAIMS = tuple((s.key, s.statement, s.figure) for s in CLAIM_SPECS)
_SPEC = {s.key: s for s in CLAIM_SPECS}


@dataclass(frozen=True)
class ClaimResult:
    """One claim checked against one run."""

    key: str
    statement: str
    figure: str
    verdict: str                      # one of VERDICTS
    criterion: str
    numbers: Mapping[str, float] = field(default_factory=dict)
    labels: Mapping[str, str] = field(default_factory=dict)
    failed: tuple[str, ...] = ()      # the parts of the criterion that failed
    reason: str = ''                  # why it is not testable
    by_construction: str = ''         # what the simulation builds in ('' = nothing)


def _result(key: str, numbers: dict, labels: dict | None = None,
            failed: tuple[str, ...] = ()) -> ClaimResult:
    s = _SPEC[key]
    return ClaimResult(s.key, s.statement, s.figure, DOES_NOT_HOLD if failed else HOLDS,
                       s.criterion, MappingProxyType(dict(numbers)),
                       MappingProxyType(dict(labels or {})), tuple(failed),
                       by_construction=s.by_construction)


def _untestable(key: str, reason: str, labels: dict | None = None,
                numbers: dict | None = None) -> ClaimResult:
    s = _SPEC[key]
    return ClaimResult(s.key, s.statement, s.figure, NOT_TESTABLE, s.criterion,
                       MappingProxyType(dict(numbers or {})),
                       MappingProxyType(dict(labels or {})), (), reason,
                       by_construction=s.by_construction)


@dataclass(frozen=True)
class ClaimInputs:
    """What the claims are judged on (see ``bip_ros.experiment.statistics``)."""

    table: dict                       # ttc_table
    stats: dict                       # phase_stats: group -> period -> arrays
    items: list                       # every Interaction
    corr: dict                        # correlation_data
    hands: dict                       # hand_profiles
    prior_velocity: float             # the model's mean phase velocity (1/s)
    rest_pa: np.ndarray               # muscle rest pressures (Pa)

    def phase(self, group: str, period: str, key: str = 'phase') -> float:
        """Median of ``key`` over ``group``'s interactions at the end of ``period``."""
        return median(self.stats[group][period][key])


# ---------------------------------------------------------------------- phase
def claim_phase_speed(d: ClaimInputs) -> ClaimResult:
    """Phase the same across speeds at every period end; phase velocity ordered by speed."""
    if not all(s in d.stats for s in MOVING):
        return _untestable('phase_speed', 'speeds missing')
    n = {f'phase.{s}.{p}': d.phase(s, p) for s in MOVING for p in PERIODS}
    diffs = {(s, p): abs(n[f'phase.{s}.{p}'] - n[f'phase.normal.{p}'])
             for s in ('fast', 'slow') for p in PERIODS}
    worst = max(diffs, key=diffs.get)
    v = {s: d.phase(s, 'moving', 'phase_velocity') for s in MOVING}
    n.update({f'velocity.{s}': v[s] for s in MOVING})
    n.update(worst_difference=diffs[worst], worst_phase=d.phase(*worst),
             worst_velocity=d.phase(*worst, 'phase_velocity'), prior_velocity=d.prior_velocity)
    failed = tuple(f for f, bad in (('phase_differs', diffs[worst] > PHASE_TOLERANCE),
                                    ('velocity_unordered',
                                     not v['slow'] < v['normal'] < v['fast'])) if bad)
    return _result('phase_speed', n, {'worst_speed': worst[0], 'worst_period': worst[1]}, failed)


def claim_velocity_variance(d: ClaimInputs) -> ClaimResult:
    """The phase velocity's spread at the end of moving grows with the speed."""
    if not all(s in d.stats for s in MOVING):
        return _untestable('velocity_variance', 'speeds missing')
    v = {s: np.asarray(d.stats[s]['moving']['phase_velocity'], float) for s in MOVING}
    sd = {s: float(np.std(v[s])) for s in MOVING}
    ok = sd['slow'] < sd['normal'] < sd['fast']
    numbers = {f'std.{s}': sd[s] for s in MOVING} | {f'n.{s}': float(v[s].size) for s in MOVING}
    return _result('velocity_variance', numbers, failed=() if ok else ('spread_unordered',))


def claim_no_movement(d: ClaimInputs) -> ClaimResult:
    """With no movement the phase stops and the robot stays (almost) at rest."""
    none_items = [it for it in d.items if it.kind == 'bip' and it.speed == 'none']
    normal_items = [it for it in d.items if it.kind == 'bip' and it.speed == 'normal']
    if not (none_items and 'none' in d.stats and normal_items):
        return _untestable('no_movement', 'no no-movement interactions')
    rest = np.asarray(d.rest_pa, float)
    n = {'final_velocity': d.phase('none', 'after', 'phase_velocity'),
         'final_phase': d.phase('none', 'after'),
         'normal_phase_before': d.phase('normal', 'before'),
         'prior_velocity': d.prior_velocity,
         'deviation_none_pa': median([np.abs(it.rec.reference - rest).max()
                                      for it in none_items]),
         'deviation_normal_pa': median([np.abs(it.rec.reference - rest).max()
                                        for it in normal_items])}
    stops = (n['final_velocity'] < 0.1 * d.prior_velocity
             and n['final_phase'] < n['normal_phase_before'] + PHASE_TOLERANCE)
    still = n['deviation_none_pa'] < 0.1 * n['deviation_normal_pa']
    failed = tuple(f for f, bad in (('phase_runs', not stops), ('robot_moves', not still)) if bad)
    return _result('no_movement', n, failed=failed)


def claim_pause(d: ClaimInputs) -> ClaimResult:
    """After an artificial pause the phase recovers to the no-pause case."""
    if not ('pause' in d.stats and 'normal' in d.stats):
        return _untestable('pause', 'no pause interactions')
    n = {'pause_s': next((float(it.rec.info.get('pause_s', 'nan')) for it in d.items
                          if it.kind == 'pause'), float('nan')),
         'pause_velocity': d.phase('pause', 'before', 'phase_velocity'),
         'moving_velocity': d.phase('pause', 'moving', 'phase_velocity'),
         'prior_velocity': d.prior_velocity,
         **{f'phase.{g}.{p}': d.phase(g, p) for g in ('pause', 'normal')
            for p in ('moving', 'after')}}
    diff = max(abs(n[f'phase.pause.{p}'] - n[f'phase.normal.{p}']) for p in ('moving', 'after'))
    low = n['pause_velocity'] < 0.25 * d.prior_velocity
    recovered = diff <= PHASE_TOLERANCE and n['moving_velocity'] > n['pause_velocity']
    failed = tuple(f for f, bad in (('velocity_not_reduced', not low),
                                    ('not_recovered', not recovered)) if bad)
    return _result('pause', n, failed=failed)


# ---------------------------------------------------------------------- TTC
def _ttc_below(key: str, col: str, d: ClaimInputs) -> ClaimResult:
    """BIP's TTC below the static trajectories' in column ``col`` of Table I."""
    cells, rows = d.table['cells'], d.table['rows']
    static_rows = [r for r in rows if r.startswith('Static')]
    bip_rows = [r for r in rows if r.startswith('BIP')]
    sm = {r: cells[(r, col)]['mean'] for r in static_rows}
    bm = {r: cells[(r, col)]['mean'] for r in bip_rows}
    if not all(np.isfinite(list(sm.values()))) or not np.isfinite(bm['BIP (normal)']):
        return _untestable(key, f'no {col} interactions', {'column': col})
    best_static = min(sm, key=sm.get)
    best = next(r for r in rows if cells[(r, col)]['best'])
    a, b = cells[('BIP (normal)', col)]['values'], cells[(best_static, col)]['values']
    labels = {'column': col, 'best': best, 'best_static': best_static}
    n = {**{f'mean.{r}': m for r, m in bm.items()}, **{f'mean.{r}': m for r, m in sm.items()},
         'significance': SIGNIFICANCE, 'n_normal': len(a), 'n_best_static': len(b)}
    if min_mann_whitney_p(len(a), len(b)) >= SIGNIFICANCE:
        return _untestable(key, f'{col}: {len(a)} BIP (normal) and {len(b)} {best_static} '
                           'interactions are too few for the one-sided Mann-Whitney test to '
                           f'reach p < {SIGNIFICANCE} (run the full protocol)', labels, n)
    n['p_normal_vs_best_static'] = p = mann_whitney_p(a, b, alternative='less')
    failed = tuple(f for f, bad in (('normal_not_below', not bm['BIP (normal)'] < min(sm.values())),
                                    ('static_best', best not in bip_rows),
                                    ('not_significant', not p < SIGNIFICANCE)) if bad)
    return _result(key, n, labels, failed)


def claim_ttc_new(d: ClaimInputs) -> ClaimResult:
    """BIP completes sooner than the static trajectories for new participants (NT)."""
    return _ttc_below('ttc_new', 'NT', d)


def claim_ttc_all(d: ClaimInputs) -> ClaimResult:
    """BIP completes sooner than the static trajectories for all participants."""
    return _ttc_below('ttc_all', 'All', d)


def claim_ttc_variance(d: ClaimInputs) -> ClaimResult:
    """The static trajectories' TTC varies less than BIP's."""
    cells, rows = d.table['cells'], d.table['rows']
    # a row with fewer than 2 interactions has no variance (statistics.variance gives 0)
    sv = [cells[(r, 'All')]['var'] for r in rows if r.startswith('Static')
          and cells[(r, 'All')]['n'] > 1]
    bv = [cells[(r, 'All')]['var'] for r in rows if r.startswith('BIP')
          and cells[(r, 'All')]['n'] > 1]
    if not (sv and bv):
        return _untestable('ttc_variance', 'no static or no BIP row with 2 interactions')
    sv, bv = float(np.mean(sv)), float(np.mean(bv))
    return _result('ttc_variance', {'static_variance': sv, 'bip_variance': bv},
                   failed=() if sv < bv else ('static_not_smaller',))


# ---------------------------------------------------------------------- hand, correlations
def claim_moves_earlier(d: ClaimInputs) -> ClaimResult:
    """The mean hand speed peaks earlier with BIP than with the static trajectories."""
    if not ('BIP' in d.hands and 'Static' in d.hands):
        return _untestable('moves_earlier', 'missing scenarios')
    tp = {k: float(h['t'][int(np.argmax(h['speed_mean']))]) for k, h in d.hands.items()}
    return _result('moves_earlier', {'peak_bip_s': tp['BIP'], 'peak_static_s': tp['Static']},
                   failed=() if tp['BIP'] < tp['Static'] else ('not_earlier',))


def claim_correlations(d: ClaimInputs) -> ClaimResult:
    """Trained muscles correlate with the hand under BIP; un-actuated static ones do not."""
    c = d.corr
    n = {'bip_trained': c['bip_frac_trained_corr'],
         'static_unactuated': c['static_frac_unactuated_corr'],
         'static_actuated': c['static_frac_actuated_corr']}
    ok = n['bip_trained'] > 0.9 and n['static_unactuated'] < 0.1
    return _result('correlations', n, failed=() if ok else ('shares',))


def _density(x: np.ndarray, lo: float, hi: float) -> float:
    return float(np.mean((x > lo) & (x <= hi))) / (hi - lo)


def claim_histogram(d: ClaimInputs) -> ClaimResult:
    """Sliding-window r of the histogram muscle: centred noise for static, bimodal for BIP."""
    c = d.corr
    labels = {'muscle': c['muscle_name']}
    hs, hb, hm = c['hist_static'], c['hist_bip'], c['hist_bip_moving']
    if not (hs.size and hb.size):
        return _untestable('histogram', f'muscle {c["muscle_name"]} is un-actuated in no static '
                           'interaction', labels)
    n = {'static_constant': c['muscle_static_constant'], 'n_static': c['n_static_total'],
         'static_mean': float(np.mean(hs)), 'static_extreme': float(np.mean(np.abs(hs) > 0.8)),
         'bip_positive': float(np.mean(hb > 0.8)), 'bip_negative': float(np.mean(hb < -0.8)),
         'bip_windows': hb.size, 'moving_windows': hm.size,
         'moving_extreme': float(np.mean(np.abs(hm) > 0.8)) if hm.size else float('nan')}
    gauss = abs(n['static_mean']) < 0.2 and n['static_extreme'] < 0.05
    # a peak at each end: the outer bin [0.8, 1] holds more windows per unit r than the
    # shoulder (0.4, 0.8), on both sides, and the ends hold 3x the static share
    peaks = (_density(hb, 0.8, 1.0) > _density(hb, 0.4, 0.8)
             and _density(hb, -1.0, -0.8) > _density(hb, -0.8, -0.4))
    bimodal = peaks and (n['bip_positive'] + n['bip_negative']) > 3 * max(n['static_extreme'],
                                                                         0.01)
    failed = tuple(f for f, bad in (('static_not_centred', not gauss),
                                    ('bip_not_bimodal', not bimodal)) if bad)
    return _result('histogram', n, labels, failed)


CLAIM_FUNCTIONS: tuple[Callable[[ClaimInputs], ClaimResult], ...] = (
    claim_phase_speed, claim_velocity_variance, claim_no_movement, claim_pause, claim_ttc_new,
    claim_ttc_all, claim_ttc_variance, claim_moves_earlier, claim_correlations, claim_histogram)


def evaluate_claims(inputs: ClaimInputs) -> list[ClaimResult]:
    """Every claim, in the order of ``CLAIMS``."""
    return [f(inputs) for f in CLAIM_FUNCTIONS]
