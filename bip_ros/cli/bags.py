"""``bip-ros bags``: bag tools that need no ROS install.

- ``info PATH...``: topics, types, counts, duration, rates, gaps and custom_data
  (:mod:`bip_ros.io.bags.info`);
- ``check PATH... [--expect-rate TOPIC=HZ ...]``: one line per problem and exit 1 when any bag
  has one (:mod:`bip_ros.io.bags.check`); PATH may be a folder of bags;
- ``repair PATH...``: rebuilds the MCAP index and ``metadata.yaml`` of a bag a killed recorder
  left (:mod:`bip_ros.io.bags.repair`).
"""
from __future__ import annotations

from bip_ros.cli.errors import CliError

__all__ = ['add_parser', 'cmd_bags']


def add_parser(sub) -> None:
    p = sub.add_parser('bags', help='bag tools without ROS (info, check, repair)',
                       description='Bag tools without ROS: info (topics, rates, gaps, '
                                   'custom_data), check (one line per problem, exit 1 when '
                                   'any), repair (a killed recorder\'s bag).')
    p.add_argument('action', choices=('info', 'check', 'repair'))
    p.add_argument('paths', nargs='+', metavar='PATH', help='bag directory (check: or a folder '
                   'of bags)')
    p.add_argument('--force', action='store_true',
                   help='repair: rewrite even a bag that rosbags opens already')
    p.add_argument('--expect-rate', action='append', default=[], metavar='TOPIC=HZ',
                   help='check: expected rate of a topic (repeatable; default '
                        '/human/right_hand=30 /pam/state=100)')
    p.add_argument('--min-duration', type=float, default=None, metavar='S',
                   help='check: shortest acceptable bag (default 1 s)')
    p.add_argument('--max-duration', type=float, default=None, metavar='S',
                   help='check: longest acceptable bag (default 120 s)')
    p.set_defaults(func=cmd_bags)


def cmd_bags(args) -> int:
    return {'info': _info, 'check': _check, 'repair': _repair}[args.action](args)


def _info(args) -> int:
    from bip_ros.io.bags.info import bag_info, format_info
    for k, path in enumerate(args.paths):
        print(('\n' if k else '') + format_info(bag_info(path)))
    return 0


def _rules(args):
    from dataclasses import replace

    from bip_ros.io.bags.check import CheckRules, parse_rate
    try:
        rates = dict(parse_rate(text) for text in args.expect_rate)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    rules = CheckRules().with_rates(rates)
    if args.min_duration is not None:
        rules = replace(rules, min_duration_s=float(args.min_duration))
    if args.max_duration is not None:
        rules = replace(rules, max_duration_s=float(args.max_duration))
    return rules


def _check(args) -> int:
    from bip_ros.io.bags import BagError, find_bags
    from bip_ros.io.bags.check import check_bag
    rules = _rules(args)
    n_bad = n = 0
    for path in args.paths:
        try:
            bags = find_bags(path)
        except BagError:
            bags = [path]           # check_bag names why it cannot be read
        for bag in bags:
            n += 1
            res = check_bag(bag, rules)
            n_bad += not res.passed
            for line in res.problems:
                print(f'{bag}: {line}')
    if n > 1 or not n_bad:
        print(f'{n - n_bad} of {n} bag(s) passed')
    return 1 if n_bad else 0


def _repair(args) -> int:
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
