"""``bip-ros report --graph``: scenarios one after the other through one running node graph.

The graph (``graph.handshake.start_graph``) is started once (again after a latched e-stop,
below). Per scenario:

1. ``/bip_node/reset`` ends the previous interaction; the smoother glides the robot back to
   rest; we wait until the measured pressures are within ``rest_tol_pa`` of rest;
2. the monitor's buffers are cleared and sim_partner's ``scenario`` parameter is set (through
   ``/sim_partner/set_parameters``) to the scenario's partner description, with
   ``start_time`` t0 = now + ``lead_s``: the hand holds the partner's rest position until t0;
3. at t0 ``/bip_node/start`` starts the interaction;
4. after ``duration_s`` (+ ``tail_s``) the Monitor's ``/human/right_hand``, ``/bip/phase``,
   ``/bip/trajectory``, ``/pam/reference``, ``/pam/state`` and ``/bip/active`` around the
   window are copied into a ``GraphWindow`` and handed to the caller's ``convert``; a
   scenario it reports a problem for is retried ``retries`` times.

A latched e-stop of pam_driver (its ``safety`` diagnostics in state ``estop``) ends every
later interaction of that graph, and only an operator may release it (``~/reset_estop``
wants the operator token): a scenario after whose window the e-stop is latched (its data is
not the interaction's) stops the graph and starts a fresh one (logs of the new one in
``<log_dir>/restart<N>``), at most ``max_restarts`` times, and runs the scenario again. Each
restart is recorded (``info['restarts']``: the scenario and the driver's faults) and logged.
On this 2-core VM a stall of over 0.1 s in the valve command stream made sim_plant's device
watchdog vent and the driver's plant check latch the e-stop once in each of two full runs of
the report's 72 graph interactions (at interactions 39 and 10).

What the windows become (a ``Recording`` and a ``PolicyHistory``) is the experiment's
business (``bip_ros.experiment.graph_runner``). Imports rclpy (through bip_ros.graph).
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

__all__ = ['GraphWindow', 'ScenarioTiming', 'GraphScenarioRun', 'run_scenarios',
           'EstopLatched', 'estop_latched']


@dataclass(frozen=True)
class GraphWindow:
    """The monitor's streams around one interaction (absolute times, s)."""

    t0: float                  # go signal
    t_call: float              # when /bip_node/start was called
    duration_s: float
    names: list
    hand_t: np.ndarray         # stamps
    hand_rx: np.ndarray        # receive times
    hand_v: np.ndarray         # (N, 3)
    reference_t: np.ndarray
    reference_v: np.ndarray
    state_t: np.ndarray
    state_v: np.ndarray
    phase_rx: np.ndarray
    phase_v: np.ndarray        # (M, 4): phase, velocity and their stds
    trajectories: list         # (stamp, rx, times, positions) per /bip/trajectory
    active: list               # (rx, value) per /bip/active
    phase_t: np.ndarray        # /bip/phase stamps: the hand sample each row followed


@dataclass(frozen=True)
class ScenarioTiming:
    """How each scenario is started and waited for."""

    lead_s: float = 0.6            # scenario set -> go signal (hand at the new rest meanwhile)
    tail_s: float = 0.3            # wait past the window for the last messages
    rest_tol_pa: float = 5000.0    # robot back at rest between interactions
    rest_timeout_s: float = 10.0
    retries: int = 1
    max_restarts: int = 2          # fresh graphs after a latched e-stop (module doc)


class EstopLatched(RuntimeError):
    """pam_driver's e-stop is latched: this graph can run no more interactions."""


def estop_latched(mon) -> str | None:
    """The driver's faults while its e-stop is latched (its last ``safety`` diagnostics),
    else None."""
    with mon.lock:
        safety = dict(mon.diag.get('pam_driver: safety', {}))
    if safety.get('state') != 'estop':
        return None
    return safety.get('faults') or 'e-stop latched'


@dataclass
class GraphScenarioRun:
    """What ``run_scenarios`` returns: one converted value and its run facts per scenario."""

    values: list
    stats: list                # start_delay_s, rest_deviation_pa, attempts, wall_s
    info: dict                 # graph facts: domain id, backend, nodes, timings, exit codes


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

    def call(self, client, what: str) -> None:
        r = self._wait(client.call_async(self.trigger.Request()), what)
        if not r.success:
            raise RuntimeError(f'{what}: {r.message}')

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


def _snapshot(mon, t0: float, t_call: float, duration_s: float, names: list) -> GraphWindow:
    """Copy the monitor's streams around [t0, t0 + duration_s] (under its lock)."""
    end = t0 + duration_s
    with mon.lock:
        hi = _window(mon.hand, t0 - 0.5, end + 0.5)
        ri = _window(mon.reference, t0, end)
        si = _window(mon.state, t0 - 0.1, end + 0.1)
        pi = _window(mon.phase, t_call, end + 0.1, by='rx')
        ti = _window(mon.traj, t0 - 0.2, end)
        return GraphWindow(
            t0, t_call, duration_s, list(names),
            np.asarray(mon.hand.t, float)[hi], np.asarray(mon.hand.rx, float)[hi],
            np.asarray([mon.hand.v[i] for i in hi], float).reshape(-1, 3),
            np.asarray(mon.reference.t, float)[ri],
            np.asarray([mon.reference.v[i] for i in ri], float),
            np.asarray(mon.state.t, float)[si], np.asarray([mon.state.v[i] for i in si], float),
            np.asarray(mon.phase.rx, float)[pi],
            np.asarray([mon.phase.v[i] for i in pi], float).reshape(-1, 4),
            [(mon.traj.t[i], mon.traj.rx[i], *mon.traj.v[i]) for i in ti],
            [(rx, v) for rx, v in zip(mon.active.rx, mon.active.v)],
            np.asarray(mon.phase.t, float)[pi])


def _one_scenario(g, mon, cl, text_at: Callable[[float], str], duration_s: float,
                  rest: np.ndarray, names: list, timing: ScenarioTiming, convert, tag: str,
                  label: str, say) -> tuple[Any, dict]:
    """Run one scenario (with retries); ``(converted value, run facts)``."""
    for attempt in range(timing.retries + 1):
        dead = [n for n, a in g.alive().items() if not a]
        if dead:
            raise RuntimeError(f'graph nodes exited: {", ".join(dead)}; logs in {g.log_dir}')
        t_reset = time.time()
        cl.call(cl.reset, '/bip_node/reset')
        dev = _wait_rest(mon, rest, t_reset, timing.rest_tol_pa, timing.rest_timeout_s)
        mon.clear()
        t0 = time.time() + timing.lead_s
        cl.set_scenario(text_at(t0))
        time.sleep(max(t0 - time.time(), 0.0))
        t_call = time.time()
        cl.call(cl.start, '/bip_node/start')
        time.sleep(max(t0 + duration_s + timing.tail_s - time.time(), 0.0))
        value, problem = convert(_snapshot(mon, t0, t_call, duration_s, mon.names or names))
        latched = estop_latched(mon)        # latched in this window: its data is not usable
        if latched:
            say(f'  graph {tag}: pam_driver, e-stop latched: {latched}'
                + (f'; {problem}' if problem else ''))
            raise EstopLatched(latched)
        if problem is None:
            return value, {'start_delay_s': t_call - t0, 'rest_deviation_pa': dev,
                           'attempts': attempt + 1}
        say(f'  graph {tag}: {problem}' + ('; retrying' if attempt < timing.retries else ''))
    raise RuntimeError(f'interaction {label} failed through the graph: {problem}; logs in '
                       f'{g.log_dir}')


def _start(start_graph, run):
    """Start a graph and its monitor (``graph.handshake.start_graph``) and wait until the
    monitor has matched bip_node's publishers; ``(graph, monitor, service clients)``."""
    g, mon = start_graph(run)
    try:
        cl = _Clients(mon)
        # the monitor must have matched bip_node's publishers before the first interaction
        # (the first full run lost interaction 1's /bip/phase to discovery and retried it)
        topics = ('/bip/phase', '/bip/trajectory', '/pam/reference', '/pam/state')
        mon.wait_for(lambda m: all(m.node.count_publishers(t) > 0 for t in topics), 20.0)
        time.sleep(0.5)
    except BaseException:
        mon.close()
        g.stop()
        raise
    return g, mon, cl


def run_scenarios(run, scenarios: list[tuple[dict, str]], duration_s: float, rest_pa,
                  names: list, convert: Callable[[int, GraphWindow], tuple[Any, str | None]],
                  timing: ScenarioTiming | None = None, describe=None,
                  log=None) -> GraphScenarioRun:
    """Start the graph (``run``: ``graph.handshake.RunOptions``) and run each
    ``(partner description, label)`` one after the other; see the module doc.
    ``convert(index, window)`` turns scenario ``index``'s window into a value and a problem
    (None when usable); ``describe(value)`` makes the per-scenario log line."""
    from bip_ros.graph.handshake import start_graph

    timing = timing or ScenarioTiming()
    say = log or (lambda m: None)
    rest = np.asarray(rest_pa, float)
    t_start = time.perf_counter()
    say(f'  starting the node graph (backend {run.backend}, logs in {run.log_dir}) ...')
    g, mon, cl = _start(start_graph, run)
    startup_s = time.perf_counter() - t_start
    say(f'  graph up on ROS_DOMAIN_ID={g.domain_id} ({startup_s:.1f} s)')
    values, stats, restarts = [], [], []
    exits: dict = {}
    try:
        j = 0
        while j < len(scenarios):
            partner, label = scenarios[j]
            t_i = time.perf_counter()
            tag = f'{j + 1}/{len(scenarios)} {label}'
            try:
                value, st = _one_scenario(
                    g, mon, cl, lambda t0, p=partner: json.dumps({'partner': p,
                                                                  'start_time': t0}),
                    duration_s, rest, names, timing, lambda w, j=j: convert(j, w), tag,
                    f'{j + 1} ({label})', say)
            except EstopLatched as exc:
                if len(restarts) >= timing.max_restarts:
                    raise RuntimeError(f'interaction {j + 1} ({label}): pam_driver, e-stop '
                                       f'latched: {exc}; after {len(restarts)} restart(s); '
                                       f'logs in {g.log_dir}') from None
                restarts.append({'interaction': j + 1, 'label': label, 'faults': str(exc),
                                 'log_dir': str(g.log_dir)})
                cl.destroy()
                mon.close()
                exits.update({f'{node} (before restart {len(restarts)})': code
                              for node, code in g.stop().items()})
                g = mon = None
                run = replace(run, log_dir=(str(Path(run.log_dir) / f'restart{len(restarts)}')
                                            if run.log_dir else None))
                say(f'  graph {tag}: a fresh graph (restart {len(restarts)} of at most '
                    f'{timing.max_restarts}; an e-stop is released only by an operator)')
                g, mon, cl = _start(start_graph, run)
                continue
            st['wall_s'] = time.perf_counter() - t_i
            values.append(value)
            stats.append(st)
            say(f'  graph {tag}: {describe(value) + " " if describe else ""}'
                f'({st["wall_s"]:.1f} s, {time.perf_counter() - t_start:.0f} s so far)')
            j += 1
        cl.destroy()
    finally:
        if mon is not None:
            mon.close()
        if g is not None:
            exits = {**exits, **g.stop()}
    return GraphScenarioRun(values, stats, {
        'domain_id': g.domain_id, 'backend': run.backend, 'nodes': sorted(g.children),
        'startup_s': startup_s, 'elapsed_s': time.perf_counter() - t_start,
        'exit_codes': exits, 'log_dir': str(g.log_dir), 'n_interactions': len(values),
        'restarts': restarts})
