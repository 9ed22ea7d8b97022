"""The evidence sentence of each claim, written from its ``ClaimResult`` (numbers, labels,
failed parts); the report's claims table and ``report.json`` show it."""
from __future__ import annotations

from typing import Callable

import numpy as np

from bip_ros.experiment.claims import NOT_TESTABLE, ClaimResult
from bip_ros.experiment.settings import MOVING, PERIOD_LABEL, PERIODS, PHASE_TOLERANCE

__all__ = ['fmt', 'evidence']


def fmt(x, d: int = 3) -> str:
    """``x`` with ``d`` decimals, 'n/a' when missing or not finite."""
    return 'n/a' if x is None or not np.isfinite(x) else f'{x:.{d}f}'


def _phase_speed(c: ClaimResult) -> str:
    n, lab = c.numbers, c.labels
    s, p = lab['worst_speed'], lab['worst_period']
    ev = ('median phase at the period ends (before/moving/after): ' + '; '.join(
        f'{g} ' + '/'.join(fmt(n[f'phase.{g}.{q}'], 2) for q in PERIODS) for g in MOVING)
        + f'. Largest difference from normal: {n["worst_difference"]:.2f} '
        f'({s}, {PERIOD_LABEL[p]}; tolerance {PHASE_TOLERANCE}). Median phase '
        f'velocity at the end of the moving period: ' + ', '.join(
            f'{g} {fmt(n[f"velocity.{g}"])} 1/s' for g in MOVING) + '.')
    if 'phase_differs' in c.failed:
        ev += (f' Not the same: {s} reaches {fmt(n["worst_phase"], 2)} at the end '
               f'of the {PERIOD_LABEL[p]} period; its median phase velocity there is '
               f'{fmt(n["worst_velocity"])} 1/s, i.e. the phase '
               + ('stalled once the hand stopped.' if n['worst_velocity']
                  < 0.25 * n['prior_velocity'] else 'ran on at a different rate.'))
    if 'velocity_unordered' in c.failed:
        ev += ' The phase velocity is not ordered by speed.'
    return ev


#: fewer interactions per speed than this make claim 2's ordering a weak test: three sample
#: spreads of so few values order by chance (bench/velocity_spread.py prints the chance for
#: a filter that follows every partner's own speed exactly: 0.29 at 2 per speed, 0.78 at 16)
FEW_PER_SPEED = 8


def _velocity_variance(c: ClaimResult) -> str:
    ev = ('spread (std across interactions) of the phase velocity at the end of the moving '
          'period: ' + ', '.join(f'{s} {fmt(c.numbers[f"std.{s}"])} 1/s' for s in MOVING)
          + ('; not ordered by speed' if c.failed else '') + '.')
    n = min((c.numbers.get(f'n.{s}', np.inf) for s in MOVING), default=np.inf)
    if n < FEW_PER_SPEED:
        ev += (f' Only {int(n)} interactions per speed: a spread of so few values orders the '
               'three speeds largely by chance, even for a filter that follows every '
               "partner's own speed exactly; the full protocol's verdict is the test.")
    return ev


def _no_movement(c: ClaimResult) -> str:
    n = c.numbers
    ev = (f'no movement: median phase velocity at the end {fmt(n["final_velocity"], 4)} 1/s '
          f'(prior {fmt(n["prior_velocity"])} 1/s; stops if < 10 % of it), median final phase '
          f'{fmt(n["final_phase"], 2)} (normal speed before moving: '
          f'{fmt(n["normal_phase_before"], 2)}); largest reference change from rest '
          f'{n["deviation_none_pa"] / 1e6:.4f} MPa vs {n["deviation_normal_pa"] / 1e6:.4f} MPa '
          f'at normal speed.')
    if 'phase_runs' in c.failed:
        ev += ' The phase did not stop.'
    if 'robot_moves' in c.failed:
        ev += ' The robot moved more than 10 % of a normal handshake.'
    return ev


def _pause(c: ClaimResult) -> str:
    n = c.numbers
    low = 'velocity_not_reduced' not in c.failed
    ev = (f'pause of {n["pause_s"]:g} s: median phase velocity at the end of the pause '
          f'{fmt(n["pause_velocity"], 4)} 1/s ({"<" if low else ">="} 25 % of the prior '
          f'{fmt(n["prior_velocity"])}), {fmt(n["moving_velocity"])} 1/s at the end of the move; '
          f'median phase at the end of moving / after: {fmt(n["phase.pause.moving"], 2)} / '
          f'{fmt(n["phase.pause.after"], 2)} vs {fmt(n["phase.normal.moving"], 2)} / '
          f'{fmt(n["phase.normal.after"], 2)} without pause.')
    if not low:
        ev += ' The phase velocity was not reduced during the pause.'
    if 'not_recovered' in c.failed:
        ev += (' The phase after the move differs from the no-pause case by more than '
               f'{PHASE_TOLERANCE}.')
    return ev


def _ttc_below(c: ClaimResult) -> str:
    n, lab = c.numbers, c.labels
    means = {k[5:]: v for k, v in n.items() if k.startswith('mean.') and np.isfinite(v)}
    p, sig = n.get('p_normal_vs_best_static', float('nan')), n['significance']
    ev = (f'{lab["column"]}: BIP means ' + ', '.join(
        f'{r[5:-1]} {fmt(m, 3)}' for r, m in means.items() if r.startswith('BIP'))
        + '; static means ' + ', '.join(
            f'{r[8:-1]} {fmt(m, 3)}' for r, m in means.items() if r.startswith('Static'))
        + f'; smallest mean: {lab["best"]}. BIP (normal) vs best static ({lab["best_static"]}): '
        f'one-sided Mann-Whitney p = {fmt(p, 4)} '
        f'({"significant" if p < sig else "not significant"} at {sig}).')
    if 'normal_not_below' in c.failed:
        ev += ' BIP (normal) is not below every static trajectory.'
    elif 'static_best' in c.failed:
        ev += f' The smallest mean is a static trajectory ({lab["best"]}).'
    if 'not_significant' in c.failed:
        ev += f' The difference is not significant (p >= {sig}).'
    return ev


def _ttc_variance(c: ClaimResult) -> str:
    n = c.numbers
    return (f'mean TTC variance (All): static {n["static_variance"]:.5f}, BIP '
            f'{n["bip_variance"]:.5f}.' + (' The static variance is not smaller.'
                                            if c.failed else ''))


def _moves_earlier(c: ClaimResult) -> str:
    n = c.numbers
    return (f'peak of the mean hand speed: BIP {n["peak_bip_s"]:.2f} s, static '
            f'{n["peak_static_s"]:.2f} s.')


def _correlations(c: ClaimResult) -> str:
    n = c.numbers
    return (f'share of (interaction, muscle) pairs with max |r| against a hand axis > 0.5: BIP, '
            f'muscles actuated in training {fmt(n["bip_trained"], 2)}; static, un-actuated '
            f'muscles {fmt(n["static_unactuated"], 2)}; static, actuated muscles '
            f'{fmt(n["static_actuated"], 2)} (holds if BIP > 0.9 and static un-actuated < 0.1).')


def _histogram(c: ClaimResult) -> str:
    n = c.numbers
    ev = (f'muscle {c.labels["muscle"]} (constant in {n["static_constant"]} of '
          f'{n["n_static"]} static interactions): static mean r {n["static_mean"]:.2f}, '
          f'share |r| > 0.8 {n["static_extreme"]:.2f}; BIP share r > 0.8 '
          f'{n["bip_positive"]:.2f}, r < -0.8 {n["bip_negative"]:.2f} '
          f'(Gaussian-like: |mean| < 0.2 and < 5 % beyond 0.8; bimodal: at each end the '
          f'[0.8, 1] bin is denser than (0.4, 0.8), and the ends hold > 3x the static share '
          f'(min 1 %)).')
    if 'static_not_centred' in c.failed:
        ev += ' The static histogram is not centred noise.'
    if 'bip_not_bimodal' in c.failed:
        ev += (f' The BIP histogram is not bimodal at the ends: only '
               f'{n["moving_windows"] / n["bip_windows"]:.0%} of the BIP windows see the hand y '
               f'move (std > 1 cm); in those {n["moving_extreme"]:.0%} have |r| > 0.8, the rest '
               f'correlate pressure noise with tracking noise.' if n['moving_windows'] else
               ' The BIP histogram is not bimodal at the ends.')
    return ev


_WRITERS: dict[str, Callable[[ClaimResult], str]] = {
    'phase_speed': _phase_speed, 'velocity_variance': _velocity_variance,
    'no_movement': _no_movement, 'pause': _pause, 'ttc_new': _ttc_below, 'ttc_all': _ttc_below,
    'ttc_variance': _ttc_variance, 'moves_earlier': _moves_earlier,
    'correlations': _correlations, 'histogram': _histogram}


def evidence(c: ClaimResult) -> str:
    """The evidence sentence of ``c`` (its reason when it is not testable)."""
    return c.reason if c.verdict == NOT_TESTABLE else _WRITERS[c.key](c)
