"""Check ROS 2 parameter files against the node specs, without ROS.

    python -m bip_ros.params.check config/*.yaml my_overrides.yaml

Prints one line per file (``ok`` or the first problem, naming file, node and key); exit code
1 when any file is refused.
"""
from __future__ import annotations

import argparse
import sys

from bip_ros.params.files import check_file
from bip_ros.params.loader import ConfigError

__all__ = ['main']


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='python -m bip_ros.params.check', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('files', nargs='+', help='ROS 2 parameter files')
    args = ap.parse_args(argv)
    bad = 0
    for path in args.files:
        try:
            check_file(path)
        except ConfigError as exc:
            print(f'[ERROR] {exc}', file=sys.stderr)
            bad += 1
        else:
            print(f'ok {path}')
    return 1 if bad else 0


if __name__ == '__main__':
    raise SystemExit(main())
