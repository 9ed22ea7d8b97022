"""``bip-ros train``: learn a BIP model from CSV files or rosbag2 (MCAP) bags, or from a
collection session folder (``bip-ros collect``; :mod:`bip_ros.cli.train_session`).

Several primitives (a library, ``bip_ros.core.library``): ``--label NAME INPUT`` per input
folder (repeatable), or ``--labels-from-bags`` (each bag's ``custom_data`` ``interaction``, as
``bip-ros simulate --interaction`` writes); every primitive gets its own prior and its own
cross-validated noise."""
from __future__ import annotations

from pathlib import Path

from bip_ros.cli.errors import CliError

__all__ = ['add_parser', 'cmd_train']


def add_parser(sub) -> None:
    p = sub.add_parser('train', help='learn a BIP model from demonstrations',
                       description='Learn a BIP model from CSV files or rosbag2 (MCAP) bags.')
    p.add_argument('inputs', nargs='*', metavar='INPUT',
                   help='CSV file, folder of CSV files, bag directory, folder of bags, or a '
                        'session folder of bip-ros collect (its manifest.json: only the '
                        'demonstrations that passed, with a report and a figure)')
    p.add_argument('--label', nargs=2, action='append', metavar=('NAME', 'INPUT'),
                   default=None, help='a primitive NAME trained on INPUT (repeatable; a NAME '
                   'may repeat): writes a library of primitives')
    p.add_argument('--labels-from-bags', action='store_true',
                   help="one primitive per bag custom_data 'interaction' label of the INPUTs")
    p.add_argument('--out', required=True, help='model file to write (exactly this path)')
    p.add_argument('--observed-columns', metavar='A:B',
                   help='observed DoFs of CSV inputs, a Python slice (end exclusive)')
    p.add_argument('--rate-hz', type=float, default=30.0,
                   help='resampling rate for bag inputs (CSV inputs are 30 Hz)')
    p.add_argument('--controlled-topic', default='/pam/state',
                   help='bag topic of the controlled DoFs (default /pam/state)')
    p.add_argument('--n-basis', type=int, default=15, help='Gaussian bases per DoF')
    p.add_argument('--width', type=float, default=None,
                   help='basis width (std, in phase units; default: centre spacing)')
    p.add_argument('--no-scale', action='store_true', help='do not standardise DoFs')
    p.add_argument('--shrinkage', type=float, default=None,
                   help='fixed covariance shrinkage in [0, 1] (default: Schäfer-Strimmer optimal)')
    p.add_argument('--noise-inflation', type=float, default=None,
                   help='fix the measurement noise: fit residual variance x F (default: the '
                        'scale per observed DoF group chosen by cross-validation)')
    p.add_argument('--phase-accel-noise', type=float, default=None, metavar='Q',
                   help='fix the phase process noise, 1/s^3 (default: chosen by '
                        'cross-validation)')
    p.add_argument('--filter', choices=('ekf', 'ebip'), default='ekf',
                   help='filter the model is meant for, recorded in the model info and used '
                        'by `bip-ros evaluate` unless it is given --filter (default ekf)')
    p.add_argument('--quiet', action='store_true', help='no progress bar or summary')
    p.set_defaults(func=cmd_train)


def _training_kwargs(args) -> dict:
    return dict(n_basis=args.n_basis, width=args.width, scale=not args.no_scale,
                shrinkage=args.shrinkage, noise_inflation=args.noise_inflation,
                phase_accel_noise=args.phase_accel_noise, show_progress=not args.quiet,
                log=None if args.quiet else print)


def _labelled_groups(args) -> dict:
    from bip_ros.io.demonstrations import group_by_label, load_inputs
    groups: dict = {}
    load = dict(observed_columns=args.observed_columns, rate_hz=args.rate_hz,
                controlled_topic=args.controlled_topic, show_progress=not args.quiet)
    if args.labels_from_bags:
        if not args.inputs:
            raise CliError('--labels-from-bags needs INPUTs')
        groups.update(group_by_label(load_inputs(args.inputs, **load)))
    elif args.inputs:
        raise CliError('with --label, give every INPUT a label (or use --labels-from-bags)')
    for name, path in args.label or []:
        groups.setdefault(name, []).extend(load_inputs([path], **load))
    return groups


def _train_library(args, out: Path) -> int:
    from bip_ros.io.demonstrations import train_library
    kwargs = _training_kwargs(args)
    lib = train_library(_labelled_groups(args), **kwargs)
    for m in lib.models:
        m.info['filter'] = args.filter
    lib.save(out)
    if not args.quiet:
        print(f'trained {len(lib)} primitives ({", ".join(lib.names)}): '
              + ', '.join(f'{n} {m.n_demos} demos phase noise {m.phase_accel_noise:g}'
                          for n, m in zip(lib.names, lib.models)) + f' -> {out}')
    return 0


def cmd_train(args) -> int:
    from bip_ros.io.demonstrations import load_inputs, train_model
    from bip_ros.io.session import is_session
    out = Path(args.out)
    if out.parent and not out.parent.exists():
        raise CliError(f'{out.parent}: output directory does not exist')
    if len(args.inputs) == 1 and not args.label and is_session(args.inputs[0]):
        from bip_ros.cli.train_session import train_on_session
        return train_on_session(args, out, print)
    if args.label or args.labels_from_bags:
        return _train_library(args, out)
    if not args.inputs:
        raise CliError('give at least one INPUT (or --label NAME INPUT)')
    demos = load_inputs(args.inputs, args.observed_columns, args.rate_hz, args.controlled_topic,
                        show_progress=not args.quiet)
    model = train_model(demos, n_basis=args.n_basis, width=args.width, scale=not args.no_scale,
                        shrinkage=args.shrinkage, noise_inflation=args.noise_inflation,
                        phase_accel_noise=args.phase_accel_noise,
                        show_progress=not args.quiet, log=None if args.quiet else print)
    model.info['filter'] = args.filter
    model.save(out)
    if not args.quiet:
        print(f'trained on {model.n_demos} demonstrations: {model.n_dof} DoFs '
              f'({len(model.observed_idx)} observed), state {model.state_dim}, '
              f'shrinkage {model.shrinkage:.3f}, phase noise {model.phase_accel_noise:g} '
              f'1/s^3, filter {args.filter} -> {out}')
    return 0
