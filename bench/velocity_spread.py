#!/usr/bin/env python3
"""Where the phase-velocity spread of report claim 2 comes from: per speed, the spread
across interactions of the filter's phase velocity at the end of the moving period (the
claim's statistic), the spread the partners' own speeds would give (velocity proportional to
1 / reach duration, scaled to the filter's mean), how much of it the filter follows (slope
and correlation against 1 / duration, the residual spread) and the filter's posterior std.

    python bench/velocity_spread.py [--full] [--seed 0] [--velocity-noise-floor F]
                                    [--no-onset-tempo] [--per-item]

--quick protocol by default (2 interactions per speed, like ``bip-ros report --quick``);
--full is the report's full protocol (16 per speed). --velocity-noise-floor runs the report's
core closed loop with ``FilterConfig.velocity_noise_floor`` set (relative process noise);
--no-onset-tempo with ``FilterConfig.onset_tempo`` off (the filter before the partner's own
tempo, ``tempo.OnsetTempo``). The last line is the chance that the claim's ordering holds
with this many interactions per speed even for a filter that followed every partner's own
speed exactly (Gaussian draws with the partner std column): what the protocol can test.
"""
import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bip_ros.experiment.report import analyse  # noqa: E402
from bip_ros.experiment.run import run_experiment  # noqa: E402
from bip_ros.experiment.settings import FULL, MOVING, QUICK  # noqa: E402


def ordering_chance(stds: list[float], n: int, draws: int = 100_000, seed: int = 0) -> float:
    """Chance that the population stds of ``n`` Gaussian draws per speed, with true stds
    ``stds`` (slow, normal, fast), come out ordered slow < normal < fast."""
    rng = np.random.default_rng(seed)
    s = [rng.standard_normal((draws, n)).std(axis=1) * sd for sd in stds]
    return float(np.mean((s[0] < s[1]) & (s[1] < s[2])))


def spread_rows(exp, a) -> dict:
    """speed -> the numbers of the module docstring, plus the per-interaction values."""
    out = {}
    for sp in MOVING:
        vals = []
        for i, it in enumerate(exp.items):
            if i in a.ends and it.kind == 'bip' and it.speed == sp and it.onset is not None:
                s = it.history.at(a.ends[i]['moving'])
                vals.append((1.0 / (it.end - it.onset), s['phase_velocity'],
                             s['phase_velocity_std'], it.participant))
        inv = np.array([v[0] for v in vals])
        vel = np.array([v[1] for v in vals])
        partner = inv * vel.mean() / inv.mean()
        slope, icpt = np.polyfit(inv, vel, 1) if inv.size > 1 else (np.nan, np.nan)
        out[sp] = {'n': vel.size, 'mean': vel.mean(), 'std': vel.std(),
                   'partner_std': partner.std(), 'slope': slope,
                   'ideal_slope': vel.mean() / inv.mean(),
                   'corr': np.corrcoef(inv, vel)[0, 1] if inv.size > 2 else np.nan,
                   'residual_std': (vel - (slope * inv + icpt)).std(),
                   'posterior_std': np.mean([v[2] for v in vals]), 'items': vals}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--full', action='store_true', help="the report's full protocol")
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--velocity-noise-floor', type=float, default=None)
    ap.add_argument('--no-onset-tempo', action='store_true',
                    help="FilterConfig.onset_tempo off (the partner's own tempo)")
    ap.add_argument('--per-item', action='store_true', help='one line per interaction')
    args = ap.parse_args()
    defaults = {}                       # FilterConfig fields of the report's core path
    if args.velocity_noise_floor is not None:
        defaults['velocity_noise_floor'] = args.velocity_noise_floor
    if args.no_onset_tempo:
        defaults['onset_tempo'] = False
    exp = run_experiment(FULL if args.full else QUICK, args.seed, None,
                         filter_overrides=defaults)
    a = analyse(exp)
    rows = spread_rows(exp, a)
    print('| speed | n | v mean | v std (claim 2) | partner std | slope / ideal | corr | '
          'residual std | posterior std |')
    print('|---|---|---|---|---|---|---|---|---|')
    for sp, r in rows.items():
        print(f"| {sp} | {r['n']} | {r['mean']:.4f} | {r['std']:.4f} | {r['partner_std']:.4f} | "
              f"{r['slope']:.3f} / {r['ideal_slope']:.3f} | {r['corr']:.2f} | "
              f"{r['residual_std']:.4f} | {r['posterior_std']:.4f} |")
        if args.per_item:
            for inv, v, sd, who in r['items']:
                print(f'    {who}  1/D {inv:.3f}  v {v:.4f}  posterior std {sd:.4f}')
    c = next(c for c in a.claims if c.key == 'velocity_variance')
    print(f'claim 2 ({c.key}): {c.verdict}; prior velocity {exp.model.phase_velocity_mean:.4f}')
    n = min(r['n'] for r in rows.values())
    p = ordering_chance([rows[s]['partner_std'] for s in ('slow', 'normal', 'fast')], n)
    print(f'chance of slow < normal < fast with {n} per speed for a filter that follows every '
          f"partner's own speed exactly: {p:.2f}")


if __name__ == '__main__':
    main()
