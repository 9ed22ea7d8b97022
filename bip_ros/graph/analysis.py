"""What a graph run achieved, from the monitor's streams: topic rates, the driver loop's
timing, final and maximum phase, interactions, hand -> trajectory latency, pressure tracking
against the reference and against the predicted trajectory.

ROS-free: the functions read the streams of anything shaped like
:class:`bip_ros.graph.monitor.Monitor` (:class:`MonitorStreams`).
"""
from __future__ import annotations

from contextlib import AbstractContextManager
from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
    from bip_ros.graph.monitor import Series

__all__ = ['MonitorStreams', 'predicted_at', 'active_spans', 'in_spans', 'ENGAGE_S', 'commits',
           'summarize', 'lag_summary']

#: an interaction's first second is not scored against the prediction (the smoother engaging)
ENGAGE_S = 1.0


class MonitorStreams(Protocol):
    """The recorded streams :func:`summarize` reads (a :class:`~bip_ros.graph.monitor.Monitor`)."""

    lock: AbstractContextManager
    hand: Series
    phase: Series
    traj: Series
    reference: Series
    state: Series
    active: Series
    latency: list[float]
    diag: dict[str, dict[str, str]]
    names: list[str] | None
    #: ``bip/interaction`` (optional: a monitor without it has no commits)
    interaction: Series


# ---------------------------------------------------------------------- analysis
def _rate(rx: list, t0: float, t1: float) -> float:
    """Mean rate (Hz) of the receive times within [t0, t1]; 0 for fewer than 3."""
    rx = np.asarray(rx)
    rx = rx[(rx >= t0) & (rx <= t1)]
    return float((len(rx) - 1) / (rx[-1] - rx[0])) if len(rx) > 2 and rx[-1] > rx[0] else 0.0


def predicted_at(mon: MonitorStreams, t: np.ndarray) -> np.ndarray:
    """The latest trajectory received before each ``t`` (header-stamp clock), evaluated at
    ``t`` by linear interpolation; NaN before the first trajectory."""
    out = np.full((len(t), len(mon.names or [])), np.nan)
    if not mon.traj.t or not mon.names:
        return out
    rx = np.asarray(mon.traj.rx)
    # receive times and stamps share the wall clock here (sim time is not used in the graph)
    idx = np.searchsorted(rx, t, side='right') - 1
    for i, k in enumerate(idx):
        if k < 0:
            continue
        times, pos = mon.traj.v[k]
        if len(times) == 0:
            continue
        tau = t[i] - mon.traj.t[k]
        for j in range(pos.shape[1]):
            out[i, j] = np.interp(tau, times, pos[:, j])
    return out


def commits(mon: MonitorStreams, t0: float = -np.inf, t1: float = np.inf) -> list[str]:
    """The primitives bip_node committed to in [t0, t1] (receive time), in order: one entry
    per commit (``bip/interaction`` going from no committed primitive to one)."""
    series = getattr(mon, 'interaction', None)
    out, prev = [], None
    for rx, v in zip(series.rx, series.v) if series is not None else ():
        if t0 <= rx <= t1 and v[2] is not None and v[2] != prev:
            out.append(v[2])
        prev = v[2]
    return out


def active_spans(mon: MonitorStreams, t_end: float) -> list[tuple[float, float]]:
    """``/bip/active`` true spans as (start, end) receive times; an open one ends at ``t_end``."""
    spans, start = [], None
    for rx, v in zip(mon.active.rx, mon.active.v):
        if v and start is None:
            start = rx
        elif not v and start is not None:
            spans.append((start, rx))
            start = None
    if start is not None:
        spans.append((start, t_end))
    return spans


def in_spans(t: np.ndarray, spans: list[tuple[float, float]], skip_s: float = ENGAGE_S,
             ) -> np.ndarray:
    """Mask of the times ``t`` inside one of ``spans``, from ``skip_s`` after its start: the
    samples :func:`summarize` scores the prediction on (with a prediction at them)."""
    t = np.asarray(t)
    mask = np.zeros(len(t), bool)
    for a, b in spans:
        mask |= (t >= a + skip_s) & (t <= b)
    return mask


def summarize(mon: MonitorStreams, t0: float, t1: float) -> dict:
    """Rates, final phase, tracking errors and latency over the receive window [t0, t1]."""
    with mon.lock:
        s: dict = {'window_s': t1 - t0}
        s['rate_hand_hz'] = _rate(mon.hand.rx, t0, t1)
        s['rate_trajectory_hz'] = _rate(mon.traj.rx, t0, t1)
        s['rate_reference_hz'] = _rate(mon.reference.rx, t0, t1)
        s['rate_state_hz'] = _rate(mon.state.rx, t0, t1)
        s['n_trajectories'] = len(mon.traj.rx)
        drv = mon.diag.get('pam_driver: control loop', {})
        for k in ('rate_hz', 'period_p50_ms', 'period_p99_ms'):
            if k in drv:
                s[f'driver_{k}'] = float(drv[k])
        ph = np.asarray(mon.phase.v) if mon.phase.v else np.zeros((0, 4))
        s['final_phase'] = float(ph[-1, 0]) if len(ph) else float('nan')
        s['max_phase'] = float(ph[:, 0].max()) if len(ph) else float('nan')
        s['interactions'] = sum(1 for v in mon.active.v if v)
        s['committed'] = commits(mon, t0, t1)
        lat = np.asarray(mon.latency) * 1e3
        if lat.size:
            s['latency_ms_p50'] = float(np.percentile(lat, 50))
            s['latency_ms_p99'] = float(np.percentile(lat, 99))
            s['latency_ms_max'] = float(lat.max())
        if mon.state.t and mon.reference.t:
            st_t, st = np.asarray(mon.state.t), np.vstack(mon.state.v)
            rf_t, rf = np.asarray(mon.reference.t), np.vstack(mon.reference.v)
            k = np.searchsorted(rf_t, st_t, side='right') - 1
            ok = k >= 0
            err = st[ok] - rf[k[ok]]
            s['tracking_rmse_pa'] = float(np.sqrt(np.mean(err ** 2))) if err.size else 0.0
            s['tracking_max_pa'] = float(np.abs(err).max()) if err.size else 0.0
            pred = predicted_at(mon, st_t)
            good = np.all(np.isfinite(pred), axis=1)
            spans = active_spans(mon, t1)
            sel = good & in_spans(st_t, spans)
            if sel.any():
                e = st[sel] - pred[sel]
                span = np.ptp(pred[sel], axis=0)
                s['prediction_rmse_pa'] = float(np.sqrt(np.mean(e ** 2)))
                s['prediction_span_pa'] = float(span.max())
                s['prediction_samples'] = int(sel.sum())
            s.update(lag_summary(mon, spans, st_t, st))
    return s


def lag_summary(mon: MonitorStreams, spans: list, st_t: np.ndarray, st: np.ndarray) -> dict:
    """Control lag (issue 13, :mod:`bip_ros.core.lag`) of the first active span: median lag
    of the moving muscles, RMSE and published samples outside the reachable set."""
    from bip_ros.core.feasible import ReachableSet
    from bip_ros.core.lag import Trajectory, lag_stats
    from bip_ros.params import MuscleSet
    if not spans or not mon.traj.t or not mon.names:
        return {}
    a, b = spans[0]
    trajs = [Trajectory(t, np.asarray(v[0], float), np.asarray(v[1], float))
             for t, v in zip(mon.traj.t, mon.traj.v) if a - 1.0 <= t <= b and len(v[0])]
    if not trajs:
        return {}
    muscles = MuscleSet.load()
    same = list(mon.names) == list(muscles.names)   # a foreign muscle set: no reachability
    reach = ReachableSet.load(muscles) if same else None
    rest = np.asarray(muscles.rest_pa, float) if same else None
    res = lag_stats(trajs, st_t, st, (trajs[0].stamp, b), reach=reach, start=rest)
    return {'lag_moving_s': res.moving_lag_s, 'lag_rmse_pa': res.rmse_pa,
            'lag_outside': res.n_outside, 'lag_samples': res.n_samples,
            'lag_moving_muscles': int(res.moving.sum())}
