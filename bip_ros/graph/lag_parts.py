"""The residual between the published prediction and the measured pressure of a graph run,
split into the parts of the chain it passes through.

The residual ``e(t) = measured(t) - pred_stamp(t)`` (``pred_stamp``: the latest trajectory by
header stamp, the quantity :mod:`bip_ros.core.lag` scores) telescopes into::

    timing    pred_rx - pred_stamp            the trajectory arrives after its stamp (latency)
    hold      F(target_cont) - pred_rx        the lead + plant model of the continuously
                                              sampled led target against the prediction
                                              (lead mismatch, re-plan transitions)
    tick      F(target_hold) - F(target_cont) the smoother's 10 Hz sample-and-hold
    smoother  F(reference) - F(target_hold)   alpha-beta and rate limiter
    driver    measured - F(reference)         PID tracking, plant beyond the model, noise

``pred_rx``: the latest trajectory by receive time; ``target``: it sampled ``lead_s`` ahead
(the smoother's feed-forward) at every smoother tick (``hold``) or at every state sample
(``cont``); ``reference``: ``/pam/reference`` held from its receive time; ``F``: this run's
FOPDT of the chain reference -> measured pressure per muscle, fitted on the run itself
(:func:`bip_ros.core.leadlag.identify`), so the driver part is what no dead time + lag
explains. Each part is reported as its RMS over the interaction and all muscles (they are not
independent, so their squares need not add up to the total's). Also: the sensor noise
(second differences of the measured pressure), the re-plan innovation (latest minus the
previous trajectory over the latest one's span), the anchor offset (each trajectory's first
point against the measured pressure then) and ``upset_s``, the time the measured pressure was
more than 15 kPa off the held reference (the driver not following: under CPU starvation its
supervisor ramps to safe after a reference or state timeout, in any setting).

ROS-free (the streams of :mod:`bip_ros.graph.streams`); used by ``bench/lag_graph.py``.
"""
from __future__ import annotations

import numpy as np

from bip_ros.core.leadlag import fopdt_response, identify

__all__ = ['graph_parts']

DT = 0.01
UPSET_PA = 15e3         # measured this far off the held reference: the driver is not following


def _latest(keys: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.searchsorted(keys, t, side='right') - 1


def _traj_at(st, idx: np.ndarray, t: np.ndarray, lead: np.ndarray) -> np.ndarray:
    """Trajectory ``idx[i]`` at ``t[i] + lead`` (per muscle), NaN where ``idx < 0``."""
    n = len(st.names)
    out = np.full((t.size, n), np.nan)
    for k in np.unique(idx[idx >= 0]):
        sel = idx == k
        times, vals = st.traj_times[k], st.traj_values[k]
        if times.size == 0:
            continue
        for j in range(n):
            out[sel, j] = np.interp(t[sel] - st.traj_t[k] + lead[j], times, vals[:, j])
    return out


def _span(st) -> tuple[float, float] | None:
    """First /bip/active span (receive times), from its first trajectory's stamp."""
    a = b = None
    for rx, v in zip(st.active_rx, st.active):
        if v and a is None:
            a = rx
        elif not v and a is not None:
            b = rx
            break
    if a is None:
        return None
    b = st.state_t[-1] if b is None else b
    ks = np.flatnonzero((st.traj_t >= a - 1.0) & (st.traj_t <= b))
    return (float(st.traj_t[ks[0]]), float(b)) if ks.size else None


def _held(t_src: np.ndarray, v: np.ndarray, t: np.ndarray) -> np.ndarray:
    k = np.clip(_latest(t_src, t), 0, len(t_src) - 1)
    return v[k]


def _rms(x: np.ndarray) -> float:
    x = x[np.all(np.isfinite(x), axis=1)]
    return float(np.sqrt(np.mean(x ** 2))) if x.size else float('nan')


def _fit(grid: np.ndarray, u: np.ndarray, y: np.ndarray, n: int):
    """Per-muscle FOPDT of held input ``u`` to ``y`` on ``grid``; returns ``F(x)``."""
    # identify() interpolates linearly: give it the held input sample by sample
    lm = identify([(grid, u, grid, y)], n, dt=DT)

    def model(x: np.ndarray) -> np.ndarray:
        out = np.empty_like(x)
        for j in range(n):
            out[:, j] = fopdt_response(x[:, j:j + 1], DT, lm.dead_time_s[j], lm.tau_s[j])[:, 0]
        return out
    return model, lm


def _median_lag(t, x, y, moving) -> float:
    """Median over the moving muscles of the xcorr lag of ``y`` behind ``x`` (s)."""
    from bip_ros.core.lag import moving_window, xcorr_lag
    lags = [xcorr_lag(t, x[:, j], y[:, j], moving_window(t, y[:, j]), 0.5)[0]
            for j in np.flatnonzero(moving)]
    lags = [v for v in lags if np.isfinite(v)]
    return float(np.median(lags)) if lags else float('nan')


def graph_parts(st, lead_s: np.ndarray | None = None) -> dict:
    """The parts (Pa; ``*_ms`` / ``*_s`` keys in ms / s, see the module doc) of one run's
    residual; ``lead_s`` (n,): the
    smoother's feed-forward (None: no lead, ``compensate_lag`` off)."""
    n = len(st.names)
    lead = np.zeros(n) if lead_s is None else np.asarray(lead_s, float)
    span = _span(st)
    if span is None or st.state.size == 0 or st.ref.size == 0:
        return {}
    a, b = span
    # a uniform grid from a little before the span (the FOPDT's start-up), state resampled
    grid = np.arange(a - 1.0, b, DT)
    meas = np.column_stack([np.interp(grid, st.state_t, st.state[:, j]) for j in range(n)])
    ref = _held(st.ref_rx, st.ref, grid)
    k_stamp = _latest(st.traj_t, grid)
    k_rx = _latest(st.traj_rx, grid)
    zero = np.zeros(n)
    pred_stamp = _traj_at(st, k_stamp, grid, zero)
    pred_rx = _traj_at(st, k_rx, grid, zero)
    cont = _traj_at(st, k_rx, grid, lead)
    tick_t = st.ref_t
    tick = _traj_at(st, _latest(st.traj_rx, tick_t), tick_t, lead)
    tgt_hold = _held(st.ref_rx, tick, grid)
    for x in (pred_rx, cont, tgt_hold):         # before the first trajectory: the reference
        bad = ~np.isfinite(x)
        x[bad] = ref[bad]
    model, lm = _fit(grid, ref, meas, n)
    f_ref, f_hold, f_cont = model(ref), model(tgt_hold), model(cont)
    w = (grid >= a) & np.all(np.isfinite(pred_stamp), axis=1)
    out = {'total': _rms((meas - pred_stamp)[w]),
           'timing': _rms((pred_rx - pred_stamp)[w]),
           'hold': _rms((f_cont - pred_rx)[w]),
           'tick': _rms((f_hold - f_cont)[w]),
           'smoother': _rms((f_ref - f_hold)[w]),
           'driver': _rms((meas - f_ref)[w]),
           'chain': _rms((f_ref - pred_rx)[w])}
    # seconds the driver did not follow its reference (> UPSET_PA on some muscle): the
    # supervisor's ramp to safe after a reference / state timeout of a CPU-starved run
    out['upset_s'] = float(np.sum(np.max(np.abs(meas - ref), axis=1)[w] > UPSET_PA) * DT)
    sel = (st.state_t >= a) & (st.state_t <= b)
    d2 = np.diff(st.state[sel], 2, axis=0)
    out['noise'] = float(np.median(np.std(d2, axis=0))) / np.sqrt(6.0) if d2.size else np.nan
    prev = _traj_at(st, k_stamp - 1, grid, zero)
    out['replan'] = _rms((pred_stamp - prev)[w & (k_stamp >= 1)])
    starts = [(st.traj_t[k] + st.traj_times[k][0], st.traj_values[k][0])
              for k in range(len(st.traj_t)) if a <= st.traj_t[k] <= b and st.traj_times[k].size]
    if starts:
        ts = np.array([s[0] for s in starts])
        v0 = np.vstack([s[1] for s in starts])
        m0 = np.column_stack([np.interp(ts, st.state_t, st.state[:, j]) for j in range(n)])
        out['anchor'] = _rms(v0 - m0)
    moving = np.ptp(meas[w], axis=0) > 20e3
    out['fit_lag_ms'] = 1e3 * float(np.median((lm.dead_time_s + lm.tau_s)[moving])) \
        if moving.any() else np.nan
    out['lead_ms'] = 1e3 * float(np.median(lead[moving])) if moving.any() else np.nan
    for key, x, y in (('lag_tgt_ms', pred_rx, tgt_hold), ('lag_ref_ms', pred_rx, ref),
                      ('lag_fref_ms', pred_rx, f_ref), ('lag_meas_ms', pred_stamp, meas)):
        out[key] = 1e3 * _median_lag(grid[w], x[w], y[w], moving)
    return out
