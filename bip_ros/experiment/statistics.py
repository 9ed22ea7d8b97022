"""Numbers of the experiment: Time-to-Completion and its table, phase at the period ends,
hand profiles, and the small statistics helpers the claims use."""
from __future__ import annotations

import numpy as np

from bip_ros.experiment.interactions import Interaction, fill_nan, state_on_hand
from bip_ros.experiment.settings import (MOVING, RATE_HZ, SIGNIFICANCE, TTC_THRESHOLD_M2,
                                         TTC_THRESHOLD_MPA2, TTC_WINDOW_S)

__all__ = ['ttc', 'ttc_table', 'period_ends', 'phase_stats', 'hand_profiles', 'median',
           'variance', 'mann_whitney_p', 'min_mann_whitney_p']


def median(x) -> float:
    """Median of ``x``, NaN when empty."""
    x = np.asarray(x, float)
    return float(np.median(x)) if x.size else float('nan')


def variance(x) -> float:
    """Sample variance (ddof 1) of ``x``, 0 with fewer than two values."""
    x = np.asarray(x, float)
    return float(np.var(x, ddof=1)) if x.size > 1 else 0.0


def mann_whitney_p(a, b, alternative: str = 'two-sided') -> float:
    """p value of the Mann-Whitney U test of ``a`` against ``b``."""
    from scipy.stats import mannwhitneyu
    return float(mannwhitneyu(a, b, alternative=alternative).pvalue)


def ttc(rec, rate_hz: float = RATE_HZ) -> float:
    """Time-to-Completion of one interaction (ratio of its length, in (0, 1]).

    ``metrics.time_to_completion`` on the hand (m) and the measured pressures (MPa), applied
    from the first window in which something moves: read literally, the first still window is
    the one before the human reacts (every static trajectory would "complete" at 0). An
    interaction in which nothing ever moves gets the literal value (the first window).
    """
    from bip_ros.core.metrics import sliding_variance, time_to_completion
    groups = {'human': fill_nan(rec.hand), 'robot': state_on_hand(rec) / 1e6}
    thr = {'human': TTC_THRESHOLD_M2, 'robot': TTC_THRESHOLD_MPA2}
    T = groups['human'].shape[0]
    window = max(int(round(TTC_WINDOW_S * rate_hz)), 1)
    moving = np.zeros(max(T - window + 1, 0), bool)
    for k, x in groups.items():
        moving |= np.any(sliding_variance(x, window) >= thr[k], axis=1)
    k0 = int(np.argmax(moving)) if moving.any() else 0
    r = time_to_completion({k: x[k0:] for k, x in groups.items()}, thr, rate_hz, TTC_WINDOW_S)
    if r >= 1.0:
        return 1.0
    return float(min(max((k0 + r * (T - k0 - 1)) / (T - 1), 1.0 / (T - 1)), 1.0))


def ttc_table(items: list[Interaction]) -> dict:
    """Table I: rows x {All, T, NT} -> mean, var, n, values, best/ns flags, p values."""
    rows = [f'BIP ({s})' for s in MOVING] + [f'Static ({k})' for k in range(1, 5)]
    subsets = {'All': lambda it: True, 'T': lambda it: it.trained, 'NT': lambda it: not it.trained}
    table: dict = {'rows': rows, 'cols': list(subsets), 'cells': {}}
    for col, keep in subsets.items():
        vals = {r: np.array([it.ttc for it in items if it.row == r and keep(it)]) for r in rows}
        means = {r: float(v.mean()) if v.size else float('nan') for r, v in vals.items()}
        finite = [r for r in rows if np.isfinite(means[r])]
        best = min(finite, key=lambda r: means[r]) if finite else None
        for r in rows:
            v = vals[r]
            p = float('nan')
            if best is not None and r != best and v.size and vals[best].size:
                p = mann_whitney_p(vals[best], v)
            table['cells'][(r, col)] = {
                'mean': means[r], 'var': variance(v), 'n': int(v.size),
                'values': v.tolist(), 'best': r == best,
                'not_significant': r != best and np.isfinite(p) and p >= SIGNIFICANCE,
                'p_vs_best': p}
    return table


def period_ends(items: list[Interaction], duration_s: float) -> dict:
    """Per BIP/pause interaction (index into ``items``): time of the end of each period (s)."""
    normal = [it for it in items if it.kind == 'bip' and it.speed == 'normal' and it.onset]
    med_on = float(np.median([it.onset for it in normal])) if normal else 0.5
    med_end = float(np.median([it.end for it in normal])) if normal else 2.5
    last = duration_s - 1.0 / RATE_HZ
    out = {}
    for i, it in enumerate(items):
        if it.kind not in ('bip', 'pause'):
            continue
        if it.onset is None:          # no movement: the normal speed's period ends
            out[i] = {'before': med_on, 'moving': med_end, 'after': last}
        else:
            out[i] = {'before': it.onset, 'moving': min(it.end, last), 'after': last}
    return out


def phase_stats(items: list[Interaction], ends: dict) -> dict:
    """group (speed or 'pause') -> period -> {phase, phase_velocity, ...: array}."""
    out: dict = {}
    for i, t_end in ends.items():
        it = items[i]
        group = 'pause' if it.kind == 'pause' else it.speed
        for period, t in t_end.items():
            s = it.history.at(t)
            d = out.setdefault(group, {}).setdefault(period, {})
            for k in ('phase', 'phase_velocity', 'phase_std', 'phase_velocity_std'):
                d.setdefault(k, []).append(s[k])
    for g in out.values():
        for d in g.values():
            for k in d:
                d[k] = np.asarray(d[k], float)
    return out


def hand_profiles(items: list[Interaction]) -> dict:
    """'BIP' / 'Static' -> mean and std of the hand position, velocity and speed over time."""
    from scipy.signal import savgol_filter

    out = {}
    for kind, sel in (('BIP', lambda it: it.kind == 'bip' and it.speed in MOVING),
                      ('Static', lambda it: it.kind == 'static')):
        group = [it for it in items if sel(it)]
        if not group:
            continue
        T = min(it.rec.hand.shape[0] for it in group)
        pos = np.stack([fill_nan(it.rec.hand[:T]) for it in group])        # (N, T, 3)
        dt = float(np.median(np.diff(group[0].rec.hand_t)))
        vel = savgol_filter(pos, 9, 2, deriv=1, delta=dt, axis=1)
        speed = np.linalg.norm(vel, axis=2)
        out[kind] = {'t': group[0].rec.hand_t[:T], 'pos_mean': pos.mean(0), 'pos_std': pos.std(0),
                     'vel_mean': vel.mean(0), 'vel_std': vel.std(0),
                     'speed_mean': speed.mean(0), 'n': len(group)}
    return out


def min_mann_whitney_p(n_a: int, n_b: int) -> float:
    """The smallest one-sided p value the exact Mann-Whitney U test can give for samples of
    ``n_a`` and ``n_b`` values (every value of one below every value of the other):
    ``1 / C(n_a + n_b, n_a)``; 1 when a sample is empty."""
    from math import comb
    return 1.0 / comb(n_a + n_b, n_a) if n_a and n_b else 1.0
