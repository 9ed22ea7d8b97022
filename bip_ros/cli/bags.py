"""``bip-ros bags``: bag maintenance. ``repair PATH...`` rebuilds the MCAP index and
``metadata.yaml`` of a bag a killed recorder left (:mod:`bip_ros.io.bags.repair`)."""
from __future__ import annotations

__all__ = ['add_parser', 'cmd_bags']


def add_parser(sub) -> None:
    p = sub.add_parser('bags', help='bag maintenance (repair the bag of a killed recorder)',
                       description='Bag maintenance.')
    p.add_argument('action', choices=('repair',))
    p.add_argument('paths', nargs='+', metavar='PATH', help='bag directory')
    p.add_argument('--force', action='store_true',
                   help='rewrite even a bag that rosbags opens already')
    p.set_defaults(func=cmd_bags)


def cmd_bags(args) -> int:
    from bip_ros.io.bags.repair import repair_bag
    for path in args.paths:
        res = repair_bag(path, force=args.force)
        if not res.repaired:
            print(f'{path}: opens cleanly, nothing to repair')
            continue
        topics = ', '.join(f'{t} {n}' for t, n in res.topics.items())
        print(f'{path}: repaired, {res.messages} messages ({topics})'
              + (f'; the damaged file ended: {res.problem}' if res.problem else ''))
    return 0
