"""``bip-ros handshake``: run the whole node graph headless and report.

The run itself is ``bip_ros.graph.handshake.run_handshake`` (start the graph and the monitor, run for
``--duration``, write plots and ``summary.json``); this module owns the options.
"""
from __future__ import annotations

from pathlib import Path

from bip_ros.cli.errors import CliError

__all__ = ['add_parser', 'cmd_handshake']


def add_parser(sub) -> None:
    p = sub.add_parser('handshake', help='run the whole node graph headless and report',
                       description='``bip-ros handshake``: the whole node graph, headless, '
                                   'against the simulated plant.')
    p.add_argument('--duration', type=float, default=15.0, help='seconds to run (default 15)')
    p.add_argument('--replay', metavar='BAG', help='drive the graph with a bag\'s hand stream '
                   'instead of sim_partner')
    p.add_argument('--out', default='out/handshake', help='folder for plots and summary.json')
    p.add_argument('--domain-id', type=int, default=None,
                   help='ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID when set, else random)')
    p.add_argument('--model', default=None, help='BIP model (default: the bundled one)')
    p.add_argument('--speed', default='normal', choices=('fast', 'normal', 'slow', 'none'),
                   help='sim_partner speed')
    p.add_argument('--publish-rate', type=float, default=None,
                   help="/bip/trajectory Hz (default: bip_node's publish_rate_hz)")
    p.add_argument('--per-observation', action='store_true',
                   help='publish /bip/trajectory after every hand observation')
    p.add_argument('--backend', choices=('sim', 'internal'), default='sim',
                   help='sim: the sim_plant node over DDS (default); internal: the plant '
                        'inside pam_driver (one process and two 500 Hz streams fewer)')
    p.add_argument('--interaction-sequence', metavar='A,B,...', default=None,
                   help='sim_partner offers these interactions in turn (comma separated, '
                        'e.g. fist_bump,high_five,handshake; with a --model of several '
                        'primitives bip_node recognises each); implies --repeat-after 2')
    p.add_argument('--repeat-after', type=float, default=None, metavar='S',
                   help="sim_partner offers the hand again S s after each interaction ends "
                        "(sim_partner's repeat_after_s; default: once, or 2 with "
                        '--interaction-sequence)')
    p.set_defaults(func=cmd_handshake)


def _check(args) -> None:
    if not (0 < args.duration <= 3600):
        raise CliError(f'--duration must lie in (0, 3600] s, got {args.duration}')
    if args.replay and not Path(args.replay).is_dir():
        raise CliError(f'{args.replay}: no such bag directory')
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        raise CliError(f'--domain-id must lie in 0..232, got {args.domain_id}')
    if args.repeat_after is not None and not 0 <= args.repeat_after <= 600:
        raise CliError(f'--repeat-after must lie in [0, 600] s, got {args.repeat_after}')


def partner_params(args) -> dict:
    """sim_partner parameters of ``--interaction-sequence`` / ``--repeat-after``."""
    from bip_ros.params.nodes.sim_partner import INTERACTIONS
    out: dict = {}
    if args.interaction_sequence:
        names = [n.strip() for n in args.interaction_sequence.split(',') if n.strip()]
        bad = [n for n in names if n not in INTERACTIONS]
        if bad or not names:
            raise CliError(f'--interaction-sequence: {bad[0] if bad else "(empty)"!r} is not '
                           f'one of {", ".join(INTERACTIONS)}')
        if args.replay:
            raise CliError('--interaction-sequence drives sim_partner, not a --replay')
        out['interaction_sequence'] = names
        out['repeat_after_s'] = 2.0
    if args.repeat_after is not None:
        out['repeat_after_s'] = float(args.repeat_after)
    return out


def cmd_handshake(args) -> int:
    _check(args)
    partner = partner_params(args)
    from bip_ros.graph.handshake import RunOptions, run_handshake
    out = Path(args.out)
    rate = {} if args.publish_rate is None else {'publish_rate_hz': args.publish_rate}
    opts = RunOptions(duration_s=args.duration, replay=args.replay, domain_id=args.domain_id,
                      model=args.model, speed=args.speed, **rate,
                      per_observation=args.per_observation, replay_rate=1.0,
                      log_dir=str(out / 'logs'), backend=args.backend,
                      partner_params=partner)
    return run_handshake(opts, out)
