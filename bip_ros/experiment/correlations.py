"""Muscle-hand correlations: mean |r| matrices, the histogram muscle and its sliding-window
correlations, and the shares of correlated (interaction, muscle) pairs."""
from __future__ import annotations

import numpy as np

from bip_ros.experiment.interactions import Interaction, fill_nan, state_on_hand
from bip_ros.experiment.settings import CORR_WINDOW, MOVING

__all__ = ['correlation_data']


def _concat(xs: list) -> np.ndarray:
    return np.concatenate(xs) if xs else np.zeros(0)


def _joint(it: Interaction) -> np.ndarray:
    """``(T, n_muscles + 3)``: pressures then hand x/y/z of one interaction."""
    return np.hstack([state_on_hand(it.rec), fill_nan(it.rec.hand)])


def _mean_abs_matrix(group: list[Interaction]):
    from bip_ros.core.metrics import pearson_matrix
    if not group:
        return None
    return np.mean([np.abs(pearson_matrix(_joint(it))) for it in group], axis=0)


def _max_r(it: Interaction, n: int) -> np.ndarray:
    """Per muscle: the largest |r| against any hand axis."""
    from bip_ros.core.metrics import pearson_matrix
    r = np.abs(pearson_matrix(_joint(it)))
    return r[:n, n:].max(axis=1)


def _histogram_muscle(static: list[Interaction], demos, n: int):
    """(muscle, constant-reference mask per static item, constant count, training activity).

    The paper's muscle: un-actuated in the static scenarios, actuated in training; the one
    constant in most static interactions, ties broken by the largest training range."""
    train_active = np.zeros(n, bool)
    for d in demos:
        train_active |= np.ptp(d.reference, axis=0) > 0
    static_const = {id(it): np.ptp(it.rec.reference, axis=0) == 0 for it in static}
    n_const = np.sum([c for c in static_const.values()], axis=0) if static else np.zeros(n)
    train_range = np.max([np.ptp(d.reference, axis=0) for d in demos], axis=0)
    score = n_const * 1e9 + np.where(train_active, train_range, -1.0)
    return int(np.argmax(score)), static_const, n_const, train_active


def _sliding(static, bip, static_const, muscle) -> dict:
    """Sliding-window r of ``muscle`` against hand y: static (where it is constant), BIP,
    and BIP restricted to windows in which hand y moves (std > 1 cm)."""
    from bip_ros.core.metrics import sliding_pearson, sliding_variance
    hist_static, hist_bip, moving_bip = [], [], []
    for it in static:
        if static_const[id(it)][muscle]:
            r = sliding_pearson(state_on_hand(it.rec)[:, muscle], fill_nan(it.rec.hand)[:, 1],
                                CORR_WINDOW)
            hist_static.append(r[np.isfinite(r)])
    for it in bip:
        hy = fill_nan(it.rec.hand)[:, 1]
        r = sliding_pearson(state_on_hand(it.rec)[:, muscle], hy, CORR_WINDOW)
        ok = np.isfinite(r)
        hist_bip.append(r[ok])
        sd = np.sqrt(sliding_variance(hy, CORR_WINDOW)[:, 0])
        moving_bip.append(r[ok & (sd > 0.01)])
    return {'hist_static': _concat(hist_static), 'hist_bip': _concat(hist_bip),
            'hist_bip_moving': _concat(moving_bip)}


def _shares(static, bip, static_const, train_active, n: int) -> dict:
    """Shares of (interaction, muscle) pairs whose max |r| against a hand axis is > 0.5."""
    bip_max = np.array([_max_r(it, n) for it in bip]) if bip else np.zeros((0, n))
    st_unact = np.concatenate([_max_r(it, n)[static_const[id(it)]] for it in static]) \
        if static else np.zeros(0)
    st_act = np.concatenate([_max_r(it, n)[~static_const[id(it)]] for it in static]) \
        if static else np.zeros(0)
    share = lambda x: float(np.mean(x > 0.5)) if x.size else float('nan')  # noqa: E731
    return {'bip_frac_trained_corr': share(bip_max[:, train_active]) if bip_max.size
            else float('nan'),
            'static_frac_unactuated_corr': share(st_unact),
            'static_frac_actuated_corr': share(st_act)}


def correlation_data(items: list[Interaction], demos, sim) -> dict:
    """Everything the correlation figures and claims need (see the module doc)."""
    n = sim.muscles.n
    static = [it for it in items if it.kind == 'static']
    bip = [it for it in items if it.kind == 'bip' and it.speed in MOVING]
    muscle, static_const, n_const, train_active = _histogram_muscle(static, demos, n)
    return {'static': _mean_abs_matrix(static), 'bip': _mean_abs_matrix(bip),
            'n_static': len(static), 'n_bip': len(bip), 'muscle': muscle,
            'muscle_name': sim.muscles.names[muscle],
            'muscle_static_constant': int(n_const[muscle]), 'n_static_total': len(static),
            'never_trained': [sim.muscles.names[i] for i in np.flatnonzero(~train_active)],
            'train_active': train_active,
            **_sliding(static, bip, static_const, muscle),
            **_shares(static, bip, static_const, train_active, n)}
