"""``bip-ros identify-lag``: identify the pressure chain's lag and store it in a model file."""
from __future__ import annotations

from pathlib import Path

from bip_ros.cli.errors import CliError

__all__ = ['add_parser', 'cmd_identify_lag']


def add_parser(sub) -> None:
    p = sub.add_parser('identify-lag', help='identify dead time + lag per muscle into a model',
                       description='Identify the dead time and first-order lag per muscle '
                                   '(smoother + driver + plant) from demonstration bags '
                                   '(reference vs measured pressure) or, without bags, from '
                                   'a simulated identification run on the plant model, and '
                                   'store it in the model (header key control_lag).')
    p.add_argument('model', help='model file to update (rewritten in place unless --out)')
    p.add_argument('bags', nargs='*', metavar='BAG',
                   help='demonstration bags or folders of bags (none: the plant model)')
    p.add_argument('--out', default=None, help='write the model here instead')
    p.add_argument('--no-smoother', action='store_true',
                   help='fit the driver + plant only (without the smoother node in front)')
    p.set_defaults(func=cmd_identify_lag)


def cmd_identify_lag(args) -> int:
    from bip_ros.core.model import BipModel
    from bip_ros.sim.lag_id import identify_from_plant, identify_from_recordings
    model = BipModel.load(args.model)
    if args.bags:
        from bip_ros.io.bags.read import find_bags, read_recording
        paths = [b for a in args.bags for b in find_bags(a)]
        if not paths:
            raise CliError(f'no bags under {" ".join(args.bags)}')
        lag = identify_from_recordings([read_recording(b) for b in paths],
                                       smoother=not args.no_smoother)
    else:
        lag = identify_from_plant()
    if lag.n != len(model.controlled_idx):
        raise CliError(f'identified {lag.n} muscles, the model controls '
                       f'{len(model.controlled_idx)}')
    model.control_lag = lag.to_dict()
    out = Path(args.out or args.model)
    model.save(out)
    lead = lag.lead_s * 1e3
    print(f'{lag.source}: dead time {lag.dead_time_s.min() * 1e3:.0f}-'
          f'{lag.dead_time_s.max() * 1e3:.0f} ms, lag {lag.tau_s.min() * 1e3:.0f}-'
          f'{lag.tau_s.max() * 1e3:.0f} ms, lead {lead.min():.0f}-{lead.max():.0f} ms -> {out}')
    return 0
