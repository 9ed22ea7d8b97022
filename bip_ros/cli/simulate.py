"""``bip-ros simulate``: write the paper's simulated demonstration and test bags.

- ``--set training``: 12 robot trajectories x 3 participants x 3 repetitions = 108 bags
  (open-loop robot, the human follows);
- ``--set test``: the static test set (trained + new participants, four speeds);
- ``--interaction NAME`` (repeatable, or ``all``): handshake, fist_bump, high_five; every
  set once per interaction, one folder per label (``OUT/[SET/]NAME``) and the label in each
  bag's custom_data (``interaction``), what ``bip-ros train --labels-from-bags`` reads;
- ``--defaults``: the package's shipped data, regenerated deterministically: a few test bags
  under ``bags/`` and ``models/default_model.npz`` trained on the 108 training demonstrations
  (seed 0).

The work is done by ``bip_ros.sim.datasets``.
"""
from __future__ import annotations

from pathlib import Path

from bip_ros.cli.errors import CliError

__all__ = ['add_parser', 'cmd_simulate']


def add_parser(sub) -> None:
    p = sub.add_parser('simulate', help='write simulated demonstration/test bags',
                       description=__doc__.splitlines()[0])
    p.add_argument('--out', help='folder to write bags into (created; bags must not exist)')
    p.add_argument('--set', dest='which', choices=('training', 'test', 'all'), default='training',
                   help='which set to write (default training)')
    p.add_argument('--seed', type=int, default=0, help='seed of participants, robot and noise')
    p.add_argument('--participants', type=int, default=None, metavar='N',
                   help='training participants (default 3); for the test set, trained ones')
    p.add_argument('--new-participants', type=int, default=5, metavar='N',
                   help='new (untrained) participants in the test set (default 5)')
    p.add_argument('--repetitions', type=int, default=None, metavar='N',
                   help='repetitions per scenario (default 3 training, 2 test)')
    p.add_argument('--trajectories', type=int, default=12, metavar='N',
                   help='training robot trajectories (default 12)')
    p.add_argument('--duration', type=float, default=10.0, help='seconds per interaction')
    p.add_argument('--interaction', action='append', default=None, metavar='NAME',
                   help='simulate this interaction (repeatable; all: every one), labelled, '
                        'one folder per label (default: the handshake, unlabelled)')
    p.add_argument('--defaults', action='store_true',
                   help='regenerate the shipped bags/ and models/default_model.npz '
                        '(into --out, default: the package share directory)')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    p.set_defaults(func=cmd_simulate)


def _check(args) -> None:
    for name in ('participants', 'repetitions'):
        v = getattr(args, name)
        if v is not None and v < 1:
            raise CliError(f'--{name} must be >= 1, got {v}')
    if args.new_participants < 0:
        raise CliError(f'--new-participants must be >= 0, got {args.new_participants}')
    if not 1 <= args.trajectories <= 12:
        raise CliError(f'--trajectories must lie in 1..12, got {args.trajectories}')
    if not (args.duration > 0 and args.duration < 600):
        raise CliError(f'--duration must lie in (0, 600) s, got {args.duration}')
    if args.interaction:
        from bip_ros.sim.repertoire import INTERACTIONS
        bad = [n for n in args.interaction if n not in INTERACTIONS + ('all',)]
        if bad:
            raise CliError(f'--interaction must be one of {", ".join(INTERACTIONS)} or all, '
                           f'got {bad[0]!r}')
        if args.defaults:
            raise CliError('--defaults and --interaction do not go together')


def _interactions(args) -> list[str] | None:
    if not args.interaction:
        return None
    from bip_ros.sim.repertoire import INTERACTIONS
    names = INTERACTIONS if 'all' in args.interaction else args.interaction
    return list(dict.fromkeys(names))


def _defaults(args, progress: bool) -> int:
    from bip_ros import paths
    from bip_ros.sim.datasets import make_defaults
    share = Path(args.out) if args.out else paths.share_dir()
    written, model = make_defaults(share, args.seed, progress)
    print(f'wrote {len(written)} bags under {share / "bags"} and {model} '
          f'({model.stat().st_size / 1e6:.2f} MB)')
    return 0


def cmd_simulate(args) -> int:
    from bip_ros.sim.datasets import simulate_sets, write_bags
    _check(args)
    progress = not args.quiet
    if args.defaults:
        return _defaults(args, progress)
    if not args.out:
        raise CliError('--out DIR is required (or --defaults)')
    sets = simulate_sets(args.which, args.seed, args.participants, args.new_participants,
                         args.repetitions, args.trajectories, args.duration, progress,
                         _interactions(args))
    out = Path(args.out)
    total = 0
    for name, recs in sets.items():
        parts = name.split('/')
        dest = out.joinpath(*(parts if args.which == 'all' else parts[1:]))
        total += len(write_bags(recs, dest, progress))
    print(f'wrote {total} bags under {out}')
    return 0
