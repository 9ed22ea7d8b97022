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

``--mode`` picks ``BIP_ROS_FAST_EXIT`` for the children (``bip_ros.ros.fast_exit``: the
process ends with ``os._exit`` right after ``run()``'s clean shutdown): ``slow`` (0, the
interpreter finalizes), ``fast`` (1) or ``both`` (each node started both ways, one after the
other, in every round; the means and their ratio fast/slow are printed at the end). With the
fast exit ``main()`` does not return: its mark is then the first ``atexit`` handler.

Usage: python bench/node_exit.py [--nodes smoother bip_node sim_partner] [--rounds 2]
       [--mode both]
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
import atexit, importlib, sys, time
atexit.register(lambda: print('MAIN_RETURNED', time.monotonic(), flush=True))
mod = importlib.import_module('bip_ros.ros.nodes.' + sys.argv[1])
sys.argv = [sys.argv[1], '--ros-args']
code = mod.main()
print('MAIN_RETURNED', time.monotonic(), flush=True)
sys.exit(code)
'''


def one(node: str, settle_s: float, fast: bool) -> tuple[float, float] | None:
    """(SIGINT -> main returned, SIGINT -> exit) in s for one start of ``node``."""
    root = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..')
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.randint(100, 232)),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONPATH=os.path.abspath(root),
               BIP_ROS_FAST_EXIT='1' if fast else '0')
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
    return (min(marks) - t0 if marks else float('nan')), t_exit - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--nodes', nargs='+', default=['smoother', 'bip_node', 'sim_partner'])
    ap.add_argument('--rounds', type=int, default=2)
    ap.add_argument('--settle', type=float, default=15.0, help='s from start to SIGINT')
    ap.add_argument('--mode', choices=('slow', 'fast', 'both'), default='both',
                    help='BIP_ROS_FAST_EXIT 0, 1, or each node both ways (default)')
    args = ap.parse_args(argv)
    modes = {'slow': [False], 'fast': [True], 'both': [False, True]}[args.mode]
    exits: dict[tuple[str, bool], list[tuple[float, float]]] = {}
    print(f'{"node":<14}{"mode":>5}{"round":>6}{"main s":>9}{"exit s":>9}{"final s":>9}'
          f'{"load":>7}')
    for r in range(args.rounds):
        for node in args.nodes:
            for fast in modes:
                mode = 'fast' if fast else 'slow'
                got = one(node, args.settle, fast)
                load = os.getloadavg()[0]
                if got is None:
                    print(f'{node:<14}{mode:>5}{r:>6}  did not start (exited before SIGINT)')
                    continue
                main_s, exit_s = got
                exits.setdefault((node, fast), []).append((exit_s, exit_s - main_s))
                print(f'{node:<14}{mode:>5}{r:>6}{main_s:>9.2f}{exit_s:>9.2f}'
                      f'{exit_s - main_s:>9.2f}{load:>7.1f}', flush=True)
    if len(modes) == 2:
        print('means: node, exit s slow / fast / ratio, final s slow / fast / ratio')
        for node in args.nodes:
            slow, fast = exits.get((node, False)), exits.get((node, True))
            if slow and fast:
                row = f'{node:<14}'
                for k in (0, 1):
                    ms = sum(x[k] for x in slow) / len(slow)
                    mf = sum(x[k] for x in fast) / len(fast)
                    row += f'{ms:>8.2f}{mf:>8.2f}{mf / ms:>7.2f}'
                print(row)
    return 0


if __name__ == '__main__':
    sys.exit(main())
