"""``bip-ros handshake``: the whole node graph, headless, against the simulated plant.

Starts ``sim_plant``, ``pam_driver``, ``smoother``, ``bip_node`` and ``sim_partner`` (or
``replayer`` with ``--replay BAG``) as separate processes (``python -m bip_ros.ros.nodes.X``) with
the package's params files, on ``--domain-id``, else the user's ``ROS_DOMAIN_ID`` when set, else
a random private one (:func:`~bip_ros.graph.processes.resolve_domain_id`), with
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, all in one process group
(:mod:`bip_ros.graph.processes`). A monitor node in this process records the topics
(:mod:`bip_ros.graph.monitor`); after ``--duration`` s the graph is stopped (SIGINT, wait, then
SIGTERM/SIGKILL to stragglers), Fast DDS shared memory is cleaned, a summary is printed
(:mod:`bip_ros.graph.analysis`) and plots are written to ``--out`` (:mod:`bip_ros.graph.plots`).

:func:`start_graph` and :class:`RunOptions` also drive the integration tests,
``bench/graph_latency.py`` and ``bip-ros report --graph``. :func:`add_parser` wires the
subcommand into an argparse parser; :func:`cmd_handshake` is the function it calls.
"""
from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from bip_ros.graph.analysis import summarize
from bip_ros.graph.errors import GraphError
from bip_ros.graph.monitor import Monitor
from bip_ros.graph.plots import plot_from_summary_monitor
from bip_ros.graph.processes import Graph, resolve_domain_id
from bip_ros.params import node_spec

__all__ = ['RunOptions', 'start_graph', 'run_handshake']



@dataclass
class RunOptions:
    """What one graph run starts: driver (sim_partner or a replayed bag), model, rates, backend."""

    duration_s: float = 15.0
    replay: str | None = None
    replay_rate: float = 1.0
    domain_id: int | None = None
    model: str | None = None
    speed: str = 'normal'
    participant: int = 0
    seed: int = 0
    publish_rate_hz: float = node_spec('bip_node')['publish_rate_hz'].default
    per_observation: bool = False
    startup_timeout_s: float = 60.0
    bip_params: dict = field(default_factory=dict)
    partner_params: dict = field(default_factory=dict)
    smoother_params: dict = field(default_factory=dict)
    log_dir: str | None = None
    backend: str = 'sim'        # sim: sim_plant node over DDS; internal: plant inside the driver
    keep_streams: bool = False  # also write out/streams.npz (graph.streams, bench/lag_graph.py)


def start_graph(opts: RunOptions) -> tuple[Graph, Monitor]:
    """Start the graph and the monitor, wait until it is up (driver state and bip_node seen),
    then start the partner's reach / the replay. Raises RuntimeError on a failed start."""
    g = Graph(opts.domain_id, Path(opts.log_dir) if opts.log_dir else None)
    mon = Monitor(g.domain_id)
    try:
        if opts.backend == 'sim':
            g.start('sim_plant')
        elif opts.backend != 'internal':
            raise ValueError(f"backend must be 'sim' or 'internal', got {opts.backend!r}")
        # the lifecycle nodes bring themselves to active (autostart; pam_driver's configure
        # waits for sim_plant's first /pam/sensor)
        g.start('pam_driver', {'backend': opts.backend, 'autostart': True})
        g.start('smoother', dict(opts.smoother_params) or None)
        bip = {'autostart': True, 'publish_rate_hz': float(opts.publish_rate_hz),
               'publish_on_observation': bool(opts.per_observation), **opts.bip_params}
        if opts.model:
            bip['model_path'] = str(Path(opts.model).resolve())
        g.start('bip_node', bip)
        if opts.replay:
            g.start('replayer', {'bag': str(Path(opts.replay).resolve()),
                                 'rate': float(opts.replay_rate), 'autoplay': False,
                                 'start_delay_s': 0.5})
        else:
            g.start('sim_partner', {'speed': opts.speed, 'participant_index': opts.participant,
                                    'seed': opts.seed, 'wait_for_restart': True,
                                    'start_delay_s': 1.0, **opts.partner_params})
        # Up = every stream seen and the driver's supervisor out of its start-up ramp (state
        # 'ok' in its /diagnostics): until then the driver may still be settling.
        ok = mon.wait_for(lambda m: m.state.rx and m.active.rx and
                          (m.hand.rx or opts.replay) and m.reference.rx and
                          m.diag.get('pam_driver: safety', {}).get('state') == 'ok',
                          opts.startup_timeout_s)
        g.require_started(ok, 'no driver state/bip_node seen')
        srv = '/replayer/start' if opts.replay else '/sim_partner/restart'
        good, msg = mon.call(srv)
        if not good:
            raise RuntimeError(f'{srv}: {msg}')
    except BaseException:
        mon.close()
        g.stop()
        raise
    return g, mon


def _print_summary(s: dict, exits: dict, out: Path, files: list[Path]) -> None:
    def f(k, fmt='{:.1f}', unit=''):
        return (fmt.format(s[k]) + unit) if k in s else 'n/a'
    print(f'rates: hand {f("rate_hand_hz")} Hz, trajectory {f("rate_trajectory_hz")} Hz, '
          f'reference {f("rate_reference_hz")} Hz, state {f("rate_state_hz")} Hz, driver loop '
          f'{f("driver_rate_hz")} Hz (period p50 {f("driver_period_p50_ms", "{:.2f}")} ms, '
          f'p99 {f("driver_period_p99_ms", "{:.2f}")} ms)')
    print(f'phase: final {f("final_phase", "{:.3f}")}, max {f("max_phase", "{:.3f}")}; '
          f'interactions started {s.get("interactions", 0)}'
          + (f'; committed to {", ".join(s["committed"])}' if s.get('committed') else ''))
    print(f'pressure tracking: measured vs reference RMSE {f("tracking_rmse_pa", "{:.0f}")} Pa '
          f'(max {f("tracking_max_pa", "{:.0f}")} Pa); measured vs predicted trajectory RMSE '
          f'{f("prediction_rmse_pa", "{:.0f}")} Pa over a span of '
          f'{f("prediction_span_pa", "{:.0f}")} Pa')
    print(f'hand -> trajectory latency: p50 {f("latency_ms_p50", "{:.2f}")} ms, '
          f'p99 {f("latency_ms_p99", "{:.2f}")} ms')
    bad = {n: c for n, c in exits.items() if c not in (0, None)}
    print(f'shutdown: {"clean" if not bad else "exit codes " + json.dumps(bad)}; '
          f'plots: {", ".join(str(p) for p in files) or "none"}; summary: {out / "summary.json"}')


def run_handshake(opts: RunOptions, out: Path) -> int:
    """Run the graph for ``opts.duration_s``, then write ``out/summary.json`` and the plots and
    print the summary. Returns 0, or 130 when interrupted (Ctrl-C).

    Raises:
        GraphError: the graph did not start.
    """
    out.mkdir(parents=True, exist_ok=True)
    try:
        domain, source = resolve_domain_id(opts.domain_id)
    except ValueError as exc:
        raise GraphError(str(exc)) from None
    opts.domain_id = domain
    shown = '(random)' if domain is None else f'{domain} (from {source})'
    print(f'starting the graph on ROS_DOMAIN_ID={shown} (logs in {out / "logs"}) ...',
          flush=True)
    try:
        g, mon = start_graph(opts)
    except RuntimeError as exc:
        raise GraphError(str(exc)) from None
    t0 = time.time()
    print(f'running {opts.duration_s:g} s on domain {g.domain_id}, driven by '
          f'{"replay of " + opts.replay if opts.replay else "sim_partner (" + opts.speed + ")"}'
          ' ...', flush=True)
    interrupted = _run_for(g, opts.duration_s, t0)
    t1 = time.time()
    exits: dict = {}
    try:
        summary = summarize(mon, t0, t1)
    finally:
        mon.close()
        exits = g.stop()
    summary['exit_codes'] = exits
    summary['domain_id'] = g.domain_id
    summary['orphans'] = g.group_members()
    files = plot_from_summary_monitor(mon, out)
    if opts.keep_streams:
        from bip_ros.graph.streams import save_streams
        save_streams(mon, out / 'streams.npz')
    (out / 'summary.json').write_text(json.dumps(summary, indent=2))
    _print_summary(summary, exits, out, files)
    return 130 if interrupted else 0


def _run_for(g: Graph, duration_s: float, t0: float) -> bool:
    """Wait until ``duration_s`` after ``t0`` or a node exits early; True if interrupted."""
    try:
        while time.time() - t0 < duration_s:
            time.sleep(0.1)
            dead = [n for n, a in g.alive().items() if not a]
            if dead:
                print(f'bip-ros: warning: {", ".join(dead)} exited early (see logs)',
                      file=sys.stderr)
                break
    except KeyboardInterrupt:
        print('interrupted; shutting down', file=sys.stderr)
        return True
    return False
