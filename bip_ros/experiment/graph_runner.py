"""The report's BIP and pause scenarios through the node graph (``bip-ros report --graph``).

``bip_ros.graph.report_graph.run_scenarios`` drives the running graph; this module chooses
what it runs (bip_node settings matching the core ``BipPolicy``, the exact ``Partner`` of each
core scenario) and turns each monitored window into what the core path produces: a
``Recording`` (times relative to the go signal t0; the hand resampled onto the exact 30 Hz
grid of the core path) and a ``PolicyHistory`` (one row per ``/bip/phase`` message, timed by
its stamp: the hand sample it followed, as the core path times its rows; one
``InferenceStep`` per ``/bip/trajectory``). An interaction
the graph cut short (``/bip/active`` False inside the window) or with too little data is
retried once. Nothing here imports rclpy.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from bip_ros.experiment.settings import RATE_HZ
from bip_ros.io.recording import Recording
from bip_ros.sim.closed_loop import (DEFAULT_REPLAN_HZ, REPORT_INTERACTION, InferenceStep,
                                     PolicyHistory)
from bip_ros.sim.partner import Partner, partner_to_dict

__all__ = ['GraphReportOptions', 'bip_node_params', 'window_to_recording', 'run_bip_graph']


@dataclass
class GraphReportOptions:
    """How the report runs its scenarios through the graph."""

    backend: str = 'sim'           # launcher backend: sim (sim_plant node) or internal
    lead_s: float = 0.6            # scenario set -> go signal (hand at the new rest meanwhile)
    tail_s: float = 0.3            # wait past the window for the last messages
    rest_tol_pa: float = 5000.0    # robot back at rest between interactions
    rest_timeout_s: float = 10.0
    startup_timeout_s: float = 90.0
    retries: int = 1
    domain_id: int | None = None


def bip_node_params(phase_accel_noise: float) -> dict:
    """bip_node settings that make it run the core ``BipPolicy``'s loop: same filter noise,
    trajectories at its re-plan rate on a 0.1 s grid up to 300 points, started and ended
    only by the runner."""
    return {'phase_accel_noise': float(phase_accel_noise), 'measurement_noise_scale': 1.0,
            'publish_rate_hz': float(DEFAULT_REPLAN_HZ), 'publish_on_observation': False,
            'trajectory_dt': 0.1,
            'lookahead_s': 0.0, 'max_trajectory_points': 300,
            # the core path's interaction rules: started at the go signal, not ended by the
            # rules inside the window (a stalled partner timer is not a lost person)
            **asdict(REPORT_INTERACTION)}


def _history(w, h_t: np.ndarray) -> PolicyHistory:
    """Phase rows timed by their stamps (bip_node stamps ``/bip/phase`` with the hand sample
    it assimilated, as the core path times a row by its sample) and one inference step per
    trajectory, from the phase row of the same observation (the trajectory's stamp)."""
    p_t = np.maximum.accumulate(np.maximum(w.phase_t - w.t0, 0.0))
    hist = PolicyHistory()
    hist.t = p_t.tolist()
    hist.phase, hist.phase_velocity, hist.phase_std, hist.phase_velocity_std = \
        (w.phase_v[:, j].tolist() for j in range(4))
    for stamp, _rx, times, pos in w.trajectories:
        if pos.size == 0:
            continue
        stamp = stamp - w.t0
        j = int(np.searchsorted(p_t, max(stamp, 0.0) + 1e-9, side='right')) - 1
        ph = w.phase_v[max(j, 0)]
        hist.steps.append(InferenceStep(
            float(stamp), int(np.sum((h_t >= 0) & (h_t <= stamp + 1e-6))), float(ph[0]),
            float(ph[1]), float(ph[2]), float(ph[3]), np.asarray(times, float), None,
            np.asarray(pos, np.float32)))
    return hist


def _rx_misplaced(w) -> int:
    """Phase rows that timing by receive order (the newest hand sample the monitor had
    received before the row, how rows were once timed) would put at another sample than the
    one they followed: a measure of delivery order under load."""
    order = np.argsort(w.hand_rx)
    k = np.searchsorted(w.hand_rx[order], w.phase_rx, side='right') - 1
    by_rx = np.where(k >= 0, w.hand_t[order][np.clip(k, 0, None)], np.nan)
    return int(np.sum(~np.isclose(by_rx, w.phase_t, rtol=0.0, atol=1e-6)))


def window_to_recording(w, info: dict, rate_hz: float = RATE_HZ
                        ) -> tuple[Recording, PolicyHistory, dict]:
    """One ``GraphWindow`` as ``(Recording, PolicyHistory, stats)``; RuntimeError when it
    holds too little data."""
    h_t, r_t, s_t = w.hand_t - w.t0, w.reference_t - w.t0, w.state_t - w.t0
    duration_s = w.duration_s
    grid = np.arange(int(round(duration_s * rate_hz))) / rate_hz
    if h_t.size < 2 or r_t.size < 2 or s_t.size < 2 or w.phase_rx.size < 1:
        raise RuntimeError(f'too little data (hand {h_t.size}, reference {r_t.size}, state '
                           f'{s_t.size}, phase {w.phase_rx.size} messages)')
    order = np.argsort(h_t)
    h_t, h_v = h_t[order], w.hand_v[order]
    hand = np.column_stack([np.interp(grid, h_t, h_v[:, a]) for a in range(3)])
    inside = h_t[(h_t >= 0) & (h_t <= duration_s)]
    gaps = np.diff(np.concatenate([[0.0], inside, [grid[-1]]])) if inside.size else [duration_s]
    rec = Recording(grid, hand, r_t, w.reference_v, s_t, w.state_v, list(w.names),
                    {**info, 'runner': 'graph'})
    hist = _history(w, h_t)
    end = w.t0 + duration_s
    cut = any(rx > w.t_call and not v for rx, v in w.active if rx < end)
    stats = {'hand_samples': int(inside.size), 'max_hand_gap_s': float(np.max(gaps)),
             'phase_messages': int(w.phase_rx.size), 'trajectories': len(hist.steps),
             'references': int(r_t.size), 'states': int(s_t.size), 'cut_short': bool(cut),
             'phase_rx_misplaced': _rx_misplaced(w)}
    return rec, hist, stats


def _label(info: dict) -> str:
    return (f'{info.get("participant", "?")} {info.get("speed", "?")}'
            + (f' pause {info["pause_s"]} s' if info.get('pause_s', '0') != '0' else '')
            + f' rep {info.get("repetition", "?")}')


def _convert(w, info: dict):
    """A window -> ``((rec, hist, stats), problem)``; problem None when it is usable."""
    try:
        rec, hist, st = window_to_recording(w, info)
    except RuntimeError as exc:
        return None, str(exc)
    return (rec, hist, st), ('interaction ended early (/bip/active False)'
                             if st['cut_short'] else None)


def _describe(value) -> str:
    _, hist, st = value
    return (f'final phase {hist.phase[-1]:.2f}, {st["trajectories"]} trajectories, '
            f'{st["hand_samples"]} hand samples')


def run_bip_graph(model_path: Path, partners: list[Partner], infos: list[dict],
                  duration_s: float, phase_accel_noise: float, muscles, log_dir: Path,
                  seed: int = 0, options: GraphReportOptions | None = None,
                  log=None) -> dict:
    """Run ``partners`` one after the other through one graph; see the module doc.

    Returns ``{'recs', 'histories', 'stats' (per interaction), 'info' (graph facts)}``.
    """
    from bip_ros.graph.handshake import RunOptions
    from bip_ros.graph.report_graph import ScenarioTiming, run_scenarios

    opts = options or GraphReportOptions()
    run = RunOptions(duration_s=duration_s, model=str(model_path), domain_id=opts.domain_id,
                     startup_timeout_s=opts.startup_timeout_s, log_dir=str(log_dir),
                     backend=opts.backend, bip_params=bip_node_params(phase_accel_noise),
                     partner_params={'seed': int(seed), 'robot_seed': int(seed)})
    timing = ScenarioTiming(lead_s=opts.lead_s, tail_s=opts.tail_s, rest_tol_pa=opts.rest_tol_pa,
                            rest_timeout_s=opts.rest_timeout_s, retries=opts.retries)
    scenarios = [(partner_to_dict(p), _label(i)) for p, i in zip(partners, infos)]

    def convert(j: int, w):
        return _convert(w, infos[j])

    res = run_scenarios(run, scenarios, duration_s, muscles.rest_pa, list(muscles.names),
                        convert, timing, describe=_describe, log=log)
    return {'recs': [v[0] for v in res.values], 'histories': [v[1] for v in res.values],
            'stats': [{**v[2], **st} for v, st in zip(res.values, res.stats)],
            'info': res.info}
