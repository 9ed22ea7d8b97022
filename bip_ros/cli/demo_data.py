"""``bip-ros demo-data``: write a small synthetic CSV data set (train/ and test/)."""
from __future__ import annotations

from pathlib import Path

__all__ = ['add_parser', 'cmd_demo_data']


def add_parser(sub) -> None:
    p = sub.add_parser('demo-data', help='write a small synthetic CSV data set')
    p.add_argument('--out', required=True, help='folder to write train/ and test/ CSVs into')
    p.add_argument('--seed', type=int, default=0)
    p.set_defaults(func=cmd_demo_data)


def cmd_demo_data(args) -> int:
    from bip_ros.core.synthetic import write_csv_set

    n_train, n_test = write_csv_set(Path(args.out), seed=args.seed)
    print(f'wrote {n_train} training and {n_test} test CSVs under {args.out}')
    return 0
