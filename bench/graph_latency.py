"""Hand observation -> /bip/trajectory latency and node rates of the running graph.

Two graph runs (sim_partner, fast reach): /bip/trajectory at bip_node's default rate (10 Hz),
then after every observation (30 Hz). Prints latency p50/p99 (receive of the hand message -> receive of the
trajectory stamped with it, both in this process), the achieved rates (hand 30, trajectory
10/30, reference 10, driver loop 500 Hz) and the driver loop's period p50/p99 beside a bare
Python absolute-deadline 500 Hz loop run in this process at the same time.
Targets: p99 <= 10 ms at 30 Hz publishing; driver mean rate >= 495 Hz.
Each run is made with the driver's ``sim`` backend (sim_plant node, 500 Hz over DDS) and with
its ``internal`` backend (plant inside the driver process), to show what the second 500 Hz
process costs on a small machine.
With ``--model`` (repeatable) every run is made with each model file, in turn within one
invocation so their figures compare as ratios on a loaded machine; ``default`` is the bundled
single-primitive model. A library model (several primitives) holds rest until it commits, so
its trajectory rate counts from the first trajectory (the rate is over first..last received)
and its latency includes the commit's one-off replay; the lines also give the primitive it
committed to.
Usage: python bench/graph_latency.py [--duration 10] [--backend sim|internal|both]
                                     [--model default --model LIB.npz] [--repeats 1]
"""
from __future__ import annotations

import argparse
import threading
import time

import numpy as np

import os, sys  # noqa: E401 - run from a checkout without install
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from bip_ros.graph.analysis import summarize
from bip_ros.graph.handshake import RunOptions, start_graph


def bare_loop(stop: threading.Event, period: float = 0.002) -> np.ndarray:
    ts, nxt = [], time.monotonic()
    while not stop.is_set():
        nxt += period
        time.sleep(max(nxt - time.monotonic(), 0.0))
        ts.append(time.monotonic())
    return np.diff(ts)


def one(per_obs: bool, duration: float, backend: str = 'sim', model: str | None = None
        ) -> dict:
    g, mon = start_graph(RunOptions(speed='fast', per_observation=per_obs, backend=backend,
                                    model=model))
    stop, out = threading.Event(), {}
    th = threading.Thread(target=lambda: out.setdefault('d', bare_loop(stop)))
    try:
        t0 = time.time()
        th.start()
        time.sleep(duration)
        stop.set()
        th.join()
        s = summarize(mon, t0, time.time())
    finally:
        mon.close()
        g.stop()
    d = out['d'] * 1e3
    s['bare_rate_hz'] = 1e3 / d.mean()
    s['bare_p50_ms'], s['bare_p99_ms'] = np.percentile(d, 50), np.percentile(d, 99)
    return s


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument('--duration', type=float, default=10.0)
    ap.add_argument('--backend', choices=('sim', 'internal', 'both'), default='both',
                    help='driver backend: sim_plant node (sim), in-process plant, or both')
    ap.add_argument('--model', action='append', default=None,
                    help="model file (repeatable; 'default': the bundled one, the default)")
    ap.add_argument('--repeats', type=int, default=1,
                    help='run every configuration this many times (interleaved)')
    a = ap.parse_args()
    backends = ('sim', 'internal') if a.backend == 'both' else (a.backend,)
    models = a.model or ['default']
    for _, backend, per_obs, model in ((r, b, p, m) for r in range(a.repeats) for b in backends
                                       for p in (False, True) for m in models):
        s = one(per_obs, a.duration, backend, None if model == 'default' else model)
        g = lambda k: s.get(k, float('nan'))  # noqa: E731
        mode = 'per observation' if per_obs else f'{RunOptions.publish_rate_hz:g} Hz'
        tag = '' if models == ['default'] else (
            f' [{os.path.basename(model)}'
            + (f' -> {",".join(s["committed"])}' if s.get('committed') else '') + ']')
        print(f'[{backend}]{tag} publishing {mode}: hand->trajectory '
              f'latency p50 {g("latency_ms_p50"):.2f} ms p99 {g("latency_ms_p99"):.2f} ms | '
              f'rates hand {g("rate_hand_hz"):.1f} traj {g("rate_trajectory_hz"):.1f} ref '
              f'{g("rate_reference_hz"):.1f} driver {g("driver_rate_hz"):.1f} Hz | driver '
              f'period p50/p99 {g("driver_period_p50_ms"):.2f}/{g("driver_period_p99_ms"):.2f} '
              f'ms, bare loop {s["bare_rate_hz"]:.1f} Hz p50/p99 {s["bare_p50_ms"]:.2f}/'
              f'{s["bare_p99_ms"]:.2f} ms')


if __name__ == '__main__':
    main()
