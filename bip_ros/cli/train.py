"""``bip-ros train``: learn a BIP model from CSV files or rosbag2 (MCAP) bags, or from a
collection session folder (``bip-ros collect``; :mod:`bip_ros.cli.train_session`)."""
from __future__ import annotations

from pathlib import Path

from bip_ros.cli.errors import CliError

__all__ = ['add_parser', 'cmd_train']


def add_parser(sub) -> None:
    p = sub.add_parser('train', help='learn a BIP model from demonstrations',
                       description='Learn a BIP model from CSV files or rosbag2 (MCAP) bags.')
    p.add_argument('inputs', nargs='+', metavar='INPUT',
                   help='CSV file, folder of CSV files, bag directory, folder of bags, or a '
                        'session folder of bip-ros collect (its manifest.json: only the '
                        'demonstrations that passed, with a report and a figure)')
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


def cmd_train(args) -> int:
    from bip_ros.io.demonstrations import load_inputs, train_model
    from bip_ros.io.session import is_session
    if len(args.inputs) == 1 and is_session(args.inputs[0]):
        out = Path(args.out)
        if out.parent and not out.parent.exists():
            raise CliError(f'{out.parent}: output directory does not exist')
        from bip_ros.cli.train_session import train_on_session
        return train_on_session(args, out, print)

    demos = load_inputs(args.inputs, args.observed_columns, args.rate_hz, args.controlled_topic,
                        show_progress=not args.quiet)
    model = train_model(demos, n_basis=args.n_basis, width=args.width, scale=not args.no_scale,
                        shrinkage=args.shrinkage, noise_inflation=args.noise_inflation,
                        phase_accel_noise=args.phase_accel_noise,
                        show_progress=not args.quiet, log=None if args.quiet else print)
    out = Path(args.out)
    if out.parent and not out.parent.exists():
        raise CliError(f'{out.parent}: output directory does not exist')
    model.info['filter'] = args.filter
    model.save(out)
    if not args.quiet:
        print(f'trained on {model.n_demos} demonstrations: {model.n_dof} DoFs '
              f'({len(model.observed_idx)} observed), state {model.state_dim}, '
              f'shrinkage {model.shrinkage:.3f}, phase noise {model.phase_accel_noise:g} '
              f'1/s^3, filter {args.filter} -> {out}')
    return 0
