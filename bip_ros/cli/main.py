"""``bip-ros``: one console script with subcommands.

Every subcommand exits 0 on success and 2 with a one-line ``bip-ros: error: ...`` on bad
input. Subcommands that need heavier modules import them only when they run.
"""
from __future__ import annotations

import argparse
import sys
from typing import Sequence

from bip_ros.cli import (bags, collect, demo_data, evaluate, handshake, identify_lag, operator,
                         report, ros2_setup, simulate, train, trajectories)
from bip_ros.cli.errors import reported_errors

__all__ = ['SUBCOMMANDS', 'build_parser', 'main']

#: one module per subcommand, each with ``add_parser(subparsers)``, in --help order
SUBCOMMANDS = (train, identify_lag, evaluate, demo_data, simulate, handshake, report, bags, collect,
               operator, ros2_setup, trajectories)


def build_parser() -> argparse.ArgumentParser:
    """The ``bip-ros`` parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog='bip-ros', description='bip-ros: one console script with subcommands (each exits '
                                    '0 on success, 2 with a one-line error on bad input).')
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    for module in SUBCOMMANDS:
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one subcommand; its exit code (2 with a one-line error on bad input)."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except reported_errors() as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f'bip-ros: error: {msg}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    sys.exit(main())
