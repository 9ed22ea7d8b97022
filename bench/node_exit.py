"""Seconds from SIGINT to process exit of single nodes, and the part spent after ``main()``
returned (interpreter finalization).

Backs the issue 16 note on ``ros2 launch`` stops: under load, nodes of the simulated graph
need longer than launch's default 5 s (SIGTERM) / 10 s (SIGKILL) to exit after SIGINT. Each
round starts every node as ``python -c`` running its ``main()`` on a private random domain
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``), waits ``--settle`` s, sends SIGINT and prints
three times per node: SIGINT -> ``main()`` returned (the node's own close, executor and node
destroyed, rclpy shut down), SIGINT -> process gone (seen by this parent), and their
difference (module teardown, C++ destructors, Fast DDS). The load average is printed with
each round: the figures scale with it on a shared machine.

Usage: python bench/node_exit.py [--nodes smoother bip_node sim_partner] [--rounds 2]
"""
from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import time

CHILD = r'''
import importlib, sys, time
mod = importlib.import_module('bip_ros.ros.nodes.' + sys.argv[1])
sys.argv = [sys.argv[1], '--ros-args']
code = mod.main()
print('MAIN_RETURNED', time.monotonic(), flush=True)
sys.exit(code)
'''


def one(node: str, settle_s: float) -> tuple[float, float] | None:
    """(SIGINT -> main returned, SIGINT -> exit) in s for one start of ``node``."""
    root = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..')
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.randint(100, 232)),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONPATH=os.path.abspath(root))
    p = subprocess.Popen([sys.executable, '-c', CHILD, node], env=env, text=True,
                         stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    time.sleep(settle_s)
    if p.poll() is not None:
        return None
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=120)
    t_exit = time.monotonic()
    marks = [float(ln.split()[1]) for ln in out.splitlines() if ln.startswith('MAIN_RETURNED')]
    return (marks[0] - t0 if marks else float('nan')), t_exit - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--nodes', nargs='+', default=['smoother', 'bip_node', 'sim_partner'])
    ap.add_argument('--rounds', type=int, default=2)
    ap.add_argument('--settle', type=float, default=15.0, help='s from start to SIGINT')
    args = ap.parse_args(argv)
    print(f'{"node":<14}{"round":>6}{"main s":>9}{"exit s":>9}{"final s":>9}{"load":>7}')
    for r in range(args.rounds):
        for node in args.nodes:
            got = one(node, args.settle)
            load = os.getloadavg()[0]
            if got is None:
                print(f'{node:<14}{r:>6}  did not start (exited before SIGINT)')
                continue
            main_s, exit_s = got
            print(f'{node:<14}{r:>6}{main_s:>9.2f}{exit_s:>9.2f}{exit_s - main_s:>9.2f}'
                  f'{load:>7.1f}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
