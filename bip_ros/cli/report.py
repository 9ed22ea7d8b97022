"""``bip-ros report``: re-run the paper's handshake experiment in simulation and write
``report.md``, ``report.json`` and the figures (``bip_ros.experiment.report.build_report``)."""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from bip_ros.cli.errors import CliError

__all__ = ['add_parser', 'cmd_report']


def add_parser(sub) -> None:
    p = sub.add_parser(
        'report', help="re-run the paper's handshake experiment in simulation and write a report",
        description="Train on the simulated 108-demonstration training set, run the paper's "
                    'test protocol (BIP closed loop vs static trajectories, 128 interactions) '
                    'and write report.md plus PNG figures.')
    p.add_argument('--out', required=True, help='folder for report.md and the figures')
    p.add_argument('--quick', action='store_true',
                   help='reduced protocol (12 demos, 2 test participants, 1 repetition)')
    p.add_argument('--seed', type=int, default=0, help='seed of every simulated set')
    p.add_argument('--graph', action='store_true',
                   help='run the BIP interactions through one running ROS node graph '
                        '(~12 s each; the static scenarios stay on the core simulator)')
    p.add_argument('--graph-backend', choices=('sim', 'internal'), default='sim',
                   help='--graph: sim = the sim_plant node over DDS (default); internal = the '
                        'plant inside pam_driver')
    p.add_argument('--graph-limit', type=int, default=None, help=argparse.SUPPRESS)
    p.add_argument('--phase-accel-noise', type=float, default=None, metavar='Q',
                   help='phase-acceleration noise of the closed-loop filter (1/s^3; default '
                        'sim.closed_loop.DEFAULT_PHASE_ACCEL_NOISE)')
    p.add_argument('--lag-features', choices=('on', 'off'), default=None,
                   help='lag compensation + feasibility projection in the core closed loop '
                        "(default: the graph's defaults, smoother compensate_lag and bip_node "
                        'feasible_trajectory)')
    p.add_argument('--recognition', default=None, metavar='MODEL',
                   help='also the recognition section: a library model file (bip-ros train '
                        '--label ...) recognising new simulated partners')
    p.add_argument('--quiet', action='store_true', help='no progress lines')
    p.set_defaults(func=cmd_report)


def _graph_option(args) -> dict | None:
    """``build_report``'s ``graph`` argument from --graph / --graph-backend / --graph-limit."""
    limit = getattr(args, 'graph_limit', None)
    if limit is not None and not (args.graph and limit >= 1):
        raise CliError('--graph-limit needs --graph and a value >= 1')
    return {'backend': args.graph_backend, 'limit': limit} if args.graph else None


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def cmd_report(args) -> int:
    from bip_ros.experiment.report import build_report

    graph = _graph_option(args)
    q = args.phase_accel_noise
    if q is not None and not (math.isfinite(q) and q >= 0):
        raise CliError(f'--phase-accel-noise must be a finite number >= 0, got {q}')
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise CliError(f'{out}: exists and is not a folder')
    out.mkdir(parents=True, exist_ok=True)
    try:
        result = build_report(out, quick=args.quick, seed=args.seed, phase_accel_noise=q,
                              log=None if args.quiet else _log, graph=graph,
                              lag_features=None if args.lag_features is None
                              else args.lag_features == 'on',
                              recognition_model=None if args.recognition is None
                              else Path(args.recognition))
    except RuntimeError as exc:
        if graph is None:
            raise
        raise CliError(f'--graph: {exc}') from None
    print(f'report: {result["report"]} ({len(result["figures"])} figures) in '
          f'{result["elapsed_s"]:.1f} s')
    return 0
