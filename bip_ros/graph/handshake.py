"""``bip-ros handshake``: the whole node graph, headless, against the simulated plant.

Starts ``sim_plant``, ``pam_driver``, ``smoother``, ``bip_node`` and ``sim_partner`` (or
``replayer`` with ``--replay BAG``) as separate processes (``python -m bip_ros.ros.nodes.X``) with
the package's params files, on a private ``ROS_DOMAIN_ID`` (random unless given) with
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
from bip_ros.graph.monitor import Monitor
from bip_ros.graph.plots import plot_from_summary_monitor
from bip_ros.graph.processes import Graph

__all__ = ['HandshakeError', 'RunOptions', 'start_graph', 'run_handshake', 'cmd_handshake',
           'add_parser']


class HandshakeError(ValueError):
    """A handshake run that cannot start (bad arguments, the graph did not come up); the message
    is one line, printed by the CLI as ``bip-ros: error: ...``."""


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
    publish_rate_hz: float = 3.0
    per_observation: bool = False
    startup_timeout_s: float = 60.0
    bip_params: dict = field(default_factory=dict)
    partner_params: dict = field(default_factory=dict)
    log_dir: str | None = None
    backend: str = 'sim'        # sim: sim_plant node over DDS; internal: plant inside the driver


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
        g.start('pam_driver', {'backend': opts.backend})
        g.start('smoother')
        bip = {'publish_rate_hz': float(opts.publish_rate_hz),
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
        dead = [n for n, a in g.alive().items() if not a]
        if dead or not ok:
            why = f'exited: {", ".join(dead)}' if dead else 'no driver state/bip_node seen'
            raise RuntimeError(f'graph did not start ({why}); logs in {g.log_dir}')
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
          f'interactions started {s.get("interactions", 0)}')
    print(f'pressure tracking: measured vs reference RMSE {f("tracking_rmse_pa", "{:.0f}")} Pa '
          f'(max {f("tracking_max_pa", "{:.0f}")} Pa); measured vs predicted trajectory RMSE '
          f'{f("prediction_rmse_pa", "{:.0f}")} Pa over a span of '
          f'{f("prediction_span_pa", "{:.0f}")} Pa')
    print(f'hand -> trajectory latency: p50 {f("latency_ms_p50", "{:.2f}")} ms, '
          f'p99 {f("latency_ms_p99", "{:.2f}")} ms')
    bad = {n: c for n, c in exits.items() if c not in (0, None)}
    print(f'shutdown: {"clean" if not bad else "exit codes " + json.dumps(bad)}; '
          f'plots: {", ".join(str(p) for p in files) or "none"}; summary: {out / "summary.json"}')


def cmd_handshake(args) -> int:
    """The ``bip-ros handshake`` command: check the arguments, then :func:`run_handshake`.

    Raises:
        HandshakeError: an argument out of range, or the graph did not start.
    """
    if not (0 < args.duration <= 3600):
        raise HandshakeError(f'--duration must lie in (0, 3600] s, got {args.duration}')
    if args.replay and not Path(args.replay).is_dir():
        raise HandshakeError(f'{args.replay}: no such bag directory')
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        raise HandshakeError(f'--domain-id must lie in 0..232, got {args.domain_id}')
    out = Path(args.out)
    opts = RunOptions(duration_s=args.duration, replay=args.replay, domain_id=args.domain_id,
                      model=args.model, speed=args.speed, publish_rate_hz=args.publish_rate,
                      per_observation=args.per_observation, replay_rate=1.0,
                      log_dir=str(out / 'logs'), backend=args.backend)
    return run_handshake(opts, out)


def run_handshake(opts: RunOptions, out: Path) -> int:
    """Run the graph for ``opts.duration_s``, then write ``out/summary.json`` and the plots and
    print the summary. Returns 0, or 130 when interrupted (Ctrl-C).

    Raises:
        HandshakeError: the graph did not start.
    """
    out.mkdir(parents=True, exist_ok=True)
    print(f'starting the graph on ROS_DOMAIN_ID={opts.domain_id or "(random)"} '
          f'(logs in {out / "logs"}) ...', flush=True)
    try:
        g, mon = start_graph(opts)
    except RuntimeError as exc:
        raise HandshakeError(str(exc)) from None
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


def add_parser(sub) -> None:
    """Add the ``handshake`` subcommand to ``sub`` (an argparse subparsers object)."""
    p = sub.add_parser('handshake', help='run the whole node graph headless and report',
                       description=__doc__.splitlines()[0])
    p.add_argument('--duration', type=float, default=15.0, help='seconds to run (default 15)')
    p.add_argument('--replay', metavar='BAG', help='drive the graph with a bag\'s hand stream '
                   'instead of sim_partner')
    p.add_argument('--out', default='out/handshake', help='folder for plots and summary.json')
    p.add_argument('--domain-id', type=int, default=None, help='ROS_DOMAIN_ID (default random)')
    p.add_argument('--model', default=None, help='BIP model (default: the bundled one)')
    p.add_argument('--speed', default='normal', choices=('fast', 'normal', 'slow', 'none'),
                   help='sim_partner speed')
    p.add_argument('--publish-rate', type=float, default=3.0, help='/bip/trajectory Hz')
    p.add_argument('--per-observation', action='store_true',
                   help='publish /bip/trajectory after every hand observation')
    p.add_argument('--backend', choices=('sim', 'internal'), default='sim',
                   help='sim: the sim_plant node over DDS (default); internal: the plant '
                        'inside pam_driver (one process and two 500 Hz streams fewer)')
    p.set_defaults(func=cmd_handshake)
