"""CPU cost of the 500 Hz pair (sim_plant + pam_driver) under each rclpy executor.

Backs the README sentence on the executor: the nodes spin on rclpy's C++ ``EventsExecutor``
by default and on the Python ``SingleThreadedExecutor`` with ``BIP_ROS_EXECUTOR=single``
(bip_ros.ros.runtime.make_executor). For each executor this starts ``sim_plant`` and
``pam_driver`` as processes with the package's params files (bip_ros.graph.processes.Graph: a
private random ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST), lets them settle for
``--warmup`` s, then measures each process's CPU time (utime + stime from /proc/<pid>/stat)
over ``--duration`` s of wall time, and prints CPU seconds per second per node, their sum and
the ratio events / single. Rounds alternate between the executors (``--rounds``) so a change
in the machine's load hits both; the medians over rounds are reported.

No reference is published, so the driver sits in its safe state, but it still runs its 500 Hz
loop, commands the valves and reads the plant's 500 Hz sensor stream: the executor's share of
the work is what differs between the runs.

Usage: python bench/executor_cpu.py [--duration 20] [--warmup 5] [--rounds 2]
"""
from __future__ import annotations

import argparse
import os
import random
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

from bip_ros.graph.processes import Graph  # noqa: E402 - after the checkout path

NODES = ('sim_plant', 'pam_driver')
EXECUTORS = {'events': '', 'single': 'single'}   # label -> BIP_ROS_EXECUTOR
CLK_TCK = os.sysconf('SC_CLK_TCK')


def cpu_seconds(pid: int) -> float:
    """utime + stime of process ``pid`` in seconds (fields 14 and 15 of /proc/<pid>/stat)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def measure(executor: str, duration_s: float, warmup_s: float) -> dict[str, float]:
    """CPU s per wall s of each node under ``executor`` ('' = default, 'single')."""
    graph = Graph(domain_id=random.SystemRandom().randint(100, 230))
    graph.env['BIP_ROS_EXECUTOR'] = executor
    try:
        children = {n: graph.start(n) for n in NODES}
        time.sleep(warmup_s)
        dead = [n for n, ok in graph.alive().items() if not ok]
        if dead:
            raise RuntimeError(f'{", ".join(dead)} exited during warm-up; logs in {graph.log_dir}')
        t0 = time.monotonic()
        c0 = {n: cpu_seconds(c.proc.pid) for n, c in children.items()}
        time.sleep(duration_s)
        c1 = {n: cpu_seconds(c.proc.pid) for n, c in children.items()}
        wall = time.monotonic() - t0
        dead = [n for n, ok in graph.alive().items() if not ok]
        if dead:
            raise RuntimeError(f'{", ".join(dead)} exited during the run; logs in {graph.log_dir}')
    finally:
        graph.stop()
    return {n: (c1[n] - c0[n]) / wall for n in NODES}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--duration', type=float, default=20.0, help='measured seconds per run')
    ap.add_argument('--warmup', type=float, default=5.0, help='seconds before measuring')
    ap.add_argument('--rounds', type=int, default=2, help='runs per executor, alternating')
    args = ap.parse_args(argv)
    results: dict[str, list[dict[str, float]]] = {k: [] for k in EXECUTORS}
    for r in range(args.rounds):
        for label, env in EXECUTORS.items():
            res = measure(env, args.duration, args.warmup)
            results[label].append(res)
            print(f'round {r + 1} {label:6s}: ' + '  '.join(f'{n} {v:.3f}' for n, v in res.items())
                  + f'  total {sum(res.values()):.3f} CPU s/s', flush=True)
    med = {label: {n: statistics.median(x[n] for x in runs) for n in NODES}
           for label, runs in results.items()}
    print(f'\nmedian CPU seconds per second over {args.rounds} round(s) of {args.duration:g} s '
          f'(os.cpu_count()={os.cpu_count()}, load average {os.getloadavg()[0]:.1f}):')
    print(f'{"executor":10s}' + ''.join(f'{n:>12s}' for n in NODES) + f'{"total":>12s}')
    for label, m in med.items():
        print(f'{label:10s}' + ''.join(f'{m[n]:12.3f}' for n in NODES) + f'{sum(m.values()):12.3f}')
    ratio = {n: med['events'][n] / med['single'][n] for n in NODES}
    total = sum(med['events'].values()) / sum(med['single'].values())
    print(f'{"events/single":10s}' + ''.join(f'{ratio[n]:12.2f}' for n in NODES) + f'{total:12.2f}')
    print(f'the EventsExecutor uses {1 - total:.0%} less CPU than the SingleThreadedExecutor '
          f'for the two 500 Hz nodes together')
    return 0


if __name__ == '__main__':
    sys.exit(main())
