"""``bip-ros report --graph``: the report's BIP scenarios through one running node graph.

The graph (``launcher.start_graph``: sim_plant or the driver's internal plant, pam_driver,
smoother, bip_node with the report's freshly trained model, sim_partner) is started once.
Per interaction:

1. ``/bip_node/reset`` ends the previous interaction; the smoother glides the robot back to
   rest; we wait until the measured pressures are within ``rest_tol_pa`` of rest;
2. the monitor's buffers are cleared and sim_partner's ``scenario`` parameter is set (through
   ``/sim_partner/set_parameters``) to the exact ``Partner`` the core path simulates for that
   scenario (same ``PartnerParams``, speed, goal, pause and seed), with ``start_time`` t0 =
   now + ``lead_s``: the hand holds the new participant's rest position until t0;
3. at t0 ``/bip_node/start`` starts the interaction (bip_node is configured not to start or
   end interactions by itself, and ``pre_start_s`` is 0, so its filter runs over [t0, t0 +
   duration] like the core's ``BipPolicy``);
4. after ``duration_s`` the Monitor's ``/human/right_hand``, ``/bip/phase``,
   ``/bip/trajectory``, ``/pam/reference`` and ``/pam/state`` are cut to the window and turned
   into a ``Recording`` (times relative to t0; the hand resampled onto the exact 30 Hz grid the
   core path uses) and a ``PolicyHistory`` (one row per ``/bip/phase`` message, timed by the
   hand sample it followed; one ``InferenceStep`` per ``/bip/trajectory``).

An interaction the graph cut short (``/bip/active`` False inside the window, a node gone) is
retried once. Imports rclpy (through the launcher); the core path never imports this module.
"""
from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bip_ros.io.recording import Recording
from bip_ros.sim.closed_loop import REPORT_INTERACTION, InferenceStep, PolicyHistory
from bip_ros.sim.partner import Partner, partner_to_dict

__all__ = ['GraphReportOptions', 'bip_node_params', 'run_bip_graph']


@dataclass
class GraphReportOptions:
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
    3 Hz trajectories on a 0.1 s grid up to 300 points, started and ended only by the runner."""
    return {'phase_accel_noise': float(phase_accel_noise), 'measurement_noise_scale': 1.0,
            'publish_rate_hz': 3.0, 'publish_on_observation': False, 'trajectory_dt': 0.1,
            'lookahead_s': 0.0, 'max_trajectory_points': 300,
            # the core path's interaction rules: started at the go signal, not ended by the
            # rules inside the window (a stalled partner timer is not a lost person)
            **dataclasses.asdict(REPORT_INTERACTION)}


class _Clients:
    """Persistent service clients on the monitor's node (no discovery per call)."""

    def __init__(self, mon, timeout_s: float = 20.0) -> None:
        from rcl_interfaces.srv import SetParameters
        from std_srvs.srv import Trigger
        self.mon = mon
        self.trigger = Trigger
        self.set_params = SetParameters
        n = mon.node
        self.start = n.create_client(Trigger, '/bip_node/start')
        self.reset = n.create_client(Trigger, '/bip_node/reset')
        self.params = n.create_client(SetParameters, '/sim_partner/set_parameters')
        for c in (self.start, self.reset, self.params):
            if not c.wait_for_service(timeout_sec=timeout_s):
                raise RuntimeError(f'{c.srv_name} not available')

    def _wait(self, fut, what: str, timeout_s: float = 10.0):
        deadline = time.monotonic() + timeout_s
        while not fut.done() and time.monotonic() < deadline:
            time.sleep(0.002)
        if not fut.done():
            raise RuntimeError(f'{what} timed out')
        return fut.result()

    def call(self, client, what: str) -> tuple[bool, str]:
        r = self._wait(client.call_async(self.trigger.Request()), what)
        return bool(r.success), r.message

    def set_scenario(self, text: str) -> None:
        from rclpy.parameter import Parameter
        req = self.set_params.Request()
        req.parameters = [Parameter('scenario', Parameter.Type.STRING, text).to_parameter_msg()]
        r = self._wait(self.params.call_async(req), 'set sim_partner scenario')
        if not r.results or not r.results[0].successful:
            raise RuntimeError('sim_partner refused the scenario: '
                               + (r.results[0].reason if r.results else 'no result'))

    def destroy(self) -> None:
        for c in (self.start, self.reset, self.params):
            self.mon.node.destroy_client(c)


def _wait_rest(mon, rest: np.ndarray, since: float, tol: float, timeout_s: float) -> float:
    """Wait for a measured state after ``since`` within ``tol`` of rest; the deviation seen."""
    deadline = time.monotonic() + timeout_s
    dev = float('inf')
    while time.monotonic() < deadline:
        with mon.lock:
            if mon.state.rx and mon.state.rx[-1] > since:
                dev = float(np.max(np.abs(mon.state.v[-1] - rest)))
        if dev <= tol:
            break
        time.sleep(0.05)
    return dev


def _window(series, t_lo: float, t_hi: float, by: str = 't'):
    """Indices of a Monitor series with stamp (``by='t'``) or receive time in [t_lo, t_hi]."""
    x = np.asarray(getattr(series, by if by == 't' else 'rx'), float)
    return np.flatnonzero((x >= t_lo) & (x <= t_hi))


def _extract(mon, t0: float, t_call: float, duration_s: float, names: list[str],
             info: dict, rate_hz: float = 30.0) -> tuple[Recording, PolicyHistory, dict]:
    end = t0 + duration_s
    with mon.lock:
        hi = _window(mon.hand, t0 - 0.5, end + 0.5)
        h_t = np.asarray(mon.hand.t, float)[hi] - t0
        h_rx = np.asarray(mon.hand.rx, float)[hi]
        h_v = np.asarray([mon.hand.v[i] for i in hi], float).reshape(-1, 3)
        ri = _window(mon.reference, t0, end)
        r_t = np.asarray(mon.reference.t, float)[ri] - t0
        r_v = np.asarray([mon.reference.v[i] for i in ri], float)
        si = _window(mon.state, t0 - 0.1, end + 0.1)
        s_t = np.asarray(mon.state.t, float)[si] - t0
        s_v = np.asarray([mon.state.v[i] for i in si], float)
        pi = _window(mon.phase, t_call, end + 0.1, by='rx')
        p_rx = np.asarray(mon.phase.rx, float)[pi]
        p_v = np.asarray([mon.phase.v[i] for i in pi], float).reshape(-1, 4)
        ti = _window(mon.traj, t0 - 0.2, end)
        trajs = [(mon.traj.t[i] - t0, mon.traj.rx[i], *mon.traj.v[i]) for i in ti]
        active = [(rx, v) for rx, v in zip(mon.active.rx, mon.active.v)]
    n = int(round(duration_s * rate_hz))
    grid = np.arange(n) / rate_hz
    if h_t.size < 2 or r_t.size < 2 or s_t.size < 2 or p_rx.size < 1:
        raise RuntimeError(f'too little data (hand {h_t.size}, reference {r_t.size}, state '
                           f'{s_t.size}, phase {p_rx.size} messages)')
    order = np.argsort(h_t)
    h_t, h_rx, h_v = h_t[order], h_rx[order], h_v[order]
    hand = np.column_stack([np.interp(grid, h_t, h_v[:, a]) for a in range(3)])
    inside = h_t[(h_t >= 0) & (h_t <= duration_s)]
    gaps = np.diff(np.concatenate([[0.0], inside, [grid[-1]]])) if inside.size else [duration_s]
    rec = Recording(grid, hand, r_t, r_v, s_t, s_v, list(names),
                    {**info, 'runner': 'graph'})
    # phase rows: timed by the newest hand sample the monitor had received before them
    rx_order = np.argsort(h_rx)
    k = np.searchsorted(h_rx[rx_order], p_rx, side='right') - 1
    p_t = np.where(k >= 0, h_t[rx_order][np.clip(k, 0, None)], p_rx - t0)
    p_t = np.maximum.accumulate(np.maximum(p_t, 0.0))
    hist = PolicyHistory()
    hist.t = p_t.tolist()
    hist.phase, hist.phase_velocity, hist.phase_std, hist.phase_velocity_std = \
        (p_v[:, j].tolist() for j in range(4))
    for stamp, rx, times, pos in trajs:
        if pos.size == 0:
            continue
        j = int(np.searchsorted(p_rx, rx, side='right')) - 1   # the state it was built from
        ph = p_v[max(j, 0)]
        hist.steps.append(InferenceStep(
            float(stamp), int(np.sum((h_t >= 0) & (h_t <= stamp + 1e-6))), float(ph[0]),
            float(ph[1]), float(ph[2]), float(ph[3]), np.asarray(times, float), None,
            np.asarray(pos, np.float32)))
    cut = any(rx > t_call and not v for rx, v in active if rx < end)
    stats = {'hand_samples': int(inside.size), 'max_hand_gap_s': float(np.max(gaps)),
             'phase_messages': int(p_rx.size), 'trajectories': len(hist.steps),
             'references': int(r_t.size), 'states': int(s_t.size), 'cut_short': bool(cut)}
    return rec, hist, stats


def run_bip_graph(model_path: Path, partners: list[Partner], infos: list[dict],
                  duration_s: float, phase_accel_noise: float, muscles, log_dir: Path,
                  seed: int = 0, options: GraphReportOptions | None = None,
                  log=None) -> dict:
    """Run ``partners`` one after the other through one graph; see the module doc.

    Returns ``{'recs', 'histories', 'stats' (per interaction), 'info' (graph facts)}``.
    """
    from bip_ros.graph.launcher import RunOptions, start_graph

    opts = options or GraphReportOptions()
    say = log or (lambda m: None)
    rest = np.asarray(muscles.rest_pa, float)
    t_start = time.perf_counter()
    run = RunOptions(duration_s=duration_s, model=str(model_path), domain_id=opts.domain_id,
                     startup_timeout_s=opts.startup_timeout_s, log_dir=str(log_dir),
                     backend=opts.backend, bip_params=bip_node_params(phase_accel_noise),
                     partner_params={'seed': int(seed), 'robot_seed': int(seed)})
    say(f'  starting the node graph (backend {opts.backend}, logs in {log_dir}) ...')
    g, mon = start_graph(run)
    startup_s = time.perf_counter() - t_start
    say(f'  graph up on ROS_DOMAIN_ID={g.domain_id} ({startup_s:.1f} s)')
    recs, hists, stats = [], [], []
    exits: dict = {}
    try:
        cl = _Clients(mon)
        # the monitor must have matched bip_node's publishers before the first interaction
        # (the first full run lost interaction 1's /bip/phase to discovery and retried it)
        topics = ('/bip/phase', '/bip/trajectory', '/pam/reference', '/pam/state')
        mon.wait_for(lambda m: all(m.node.count_publishers(t) > 0 for t in topics), 20.0)
        time.sleep(0.5)
        for j, (partner, info) in enumerate(zip(partners, infos)):
            t_i = time.perf_counter()
            label = (f'{info.get("participant", "?")} {info.get("speed", "?")}'
                     + (f' pause {info["pause_s"]} s' if info.get('pause_s', '0') != '0' else '')
                     + f' rep {info.get("repetition", "?")}')
            for attempt in range(opts.retries + 1):
                dead = [n for n, a in g.alive().items() if not a]
                if dead:
                    raise RuntimeError(f'graph nodes exited: {", ".join(dead)}; logs in '
                                       f'{g.log_dir}')
                t_reset = time.time()
                ok, msg = cl.call(cl.reset, '/bip_node/reset')
                if not ok:
                    raise RuntimeError(f'/bip_node/reset: {msg}')
                dev = _wait_rest(mon, rest, t_reset, opts.rest_tol_pa, opts.rest_timeout_s)
                mon.clear()
                t0 = time.time() + opts.lead_s
                cl.set_scenario(json.dumps({'partner': partner_to_dict(partner),
                                            'start_time': t0}))
                time.sleep(max(t0 - time.time(), 0.0))
                t_call = time.time()
                ok, msg = cl.call(cl.start, '/bip_node/start')
                if not ok:
                    raise RuntimeError(f'/bip_node/start: {msg}')
                time.sleep(max(t0 + duration_s + opts.tail_s - time.time(), 0.0))
                try:
                    rec, hist, st = _extract(mon, t0, t_call, duration_s,
                                             mon.names or list(muscles.names), info)
                    problem = 'interaction ended early (/bip/active False)' \
                        if st['cut_short'] else None
                except RuntimeError as exc:
                    problem, rec, hist, st = str(exc), None, None, {}
                if problem is None:
                    break
                say(f'  graph {j + 1}/{len(partners)} {label}: {problem}'
                    + ('; retrying' if attempt < opts.retries else ''))
            if problem is not None:
                raise RuntimeError(f'interaction {j + 1} ({label}) failed through the graph: '
                                   f'{problem}; logs in {g.log_dir}')
            st.update({'start_delay_s': t_call - t0, 'rest_deviation_pa': dev,
                       'attempts': attempt + 1, 'wall_s': time.perf_counter() - t_i})
            recs.append(rec)
            hists.append(hist)
            stats.append(st)
            say(f'  graph {j + 1}/{len(partners)} {label}: final phase {hist.phase[-1]:.2f}, '
                f'{st["trajectories"]} trajectories, {st["hand_samples"]} hand samples '
                f'({st["wall_s"]:.1f} s, {time.perf_counter() - t_start:.0f} s so far)')
        cl.destroy()
    finally:
        mon.close()
        exits = g.stop()
    return {'recs': recs, 'histories': hists, 'stats': stats,
            'info': {'domain_id': g.domain_id, 'backend': opts.backend,
                     'nodes': sorted(g.children), 'startup_s': startup_s,
                     'elapsed_s': time.perf_counter() - t_start, 'exit_codes': exits,
                     'log_dir': str(g.log_dir), 'n_interactions': len(recs)}}
