#!/usr/bin/env python3
"""bip_node's own cost per hand observation, in-process (no DDS, no other node): a model file
(``default``: the bundled one; a library: several primitives) and new simulated partners
performing each interaction, fed straight to the node's observation path.

Prints per model and publishing mode (after every observation, or every third observation as
the 10 Hz timer does) the mean / p50 / p99 / max ms of one observation (filter or recogniser,
``bip/phase``, ``bip/interaction``, the roll-out, feasibility projection and messages when a
trajectory is due), split for a library into the observations before a commit, the commit's
own observation (its trajectory is the first one the robot gets) and those after it.

    python bench/bip_node_cost.py [--model default --model LIB.npz] [--partners 2]

Timings on shared VMs vary with CPU steal: compare the figures of one run as ratios.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path


def _streams(n_partners: int):
    import numpy as np
    from bip_ros.sim.protocol import bip_test_partners
    out = []
    for name in ('handshake', 'fist_bump', 'high_five'):
        for partner, _ in bip_test_partners(seed=100, n_trained=0, n_new=n_partners,
                                            speeds=('fast', 'normal'), n_repetitions=1,
                                            interaction=name, prefix='N'):
            end = partner.end_time or 5.0
            t = np.arange(int(np.ceil((end + 1.5) * 30)) + 1) / 30.0
            out.append((t, np.array([partner.sample(v) for v in t])))
    return out


def _run(model: str, per_obs: bool, streams) -> dict:
    import numpy as np
    from rclpy.parameter import Parameter
    from bip_ros.ros.convert import sec_to_stamp
    from bip_ros.ros.nodes.bip_node import BipNode
    from bip_ros.ros.runtime import bring_up
    ov = [Parameter('publish_on_observation', value=per_obs)]
    if model != 'default':
        ov.append(Parameter('model_path', value=model))
    node = BipNode(parameter_overrides=ov)
    node.get_logger().set_level(40)     # errors only
    bring_up(node)
    ms, cat, base = [], [], 1000.0
    try:
        for t, hand in streams:
            node._srv_reset(None, type('Resp', (), {})())
            was_ready = False
            for k, (tt, y) in enumerate(zip(t, hand)):
                st = base + float(tt)
                t0 = time.perf_counter()
                node._hand_stamp_msg = sec_to_stamp(st)
                node._observe(st, np.asarray(y, float), st, 1 / 30 if k else None)
                if not per_obs and k % 3 == 2 and node.active and node.fresh:
                    node._publish_trajectory()
                ms.append((time.perf_counter() - t0) * 1e3)
                ready = bool(getattr(node.filter, 'ready', True))
                cat.append('before commit' if not ready else
                           'commit' if not was_ready and hasattr(node.filter, 'ready')
                           else 'after commit')
                was_ready = ready
            base += 100.0
    finally:
        node.destroy_node()
    ms, cat = np.array(ms), np.array(cat)
    return {'all': ms, **{c: ms[cat == c] for c in ('before commit', 'commit',
                                                    'after commit')}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--model', action='append', default=None,
                    help="model file (repeatable; 'default': the bundled one)")
    ap.add_argument('--partners', type=int, default=2, help='new partners per interaction')
    ap.add_argument('--threads', type=int, default=1, help='BLAS threads (one core: 1)')
    args = ap.parse_args()
    for var in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS'):
        os.environ[var] = str(args.threads)
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    import numpy as np
    import rclpy
    rclpy.init()
    try:
        streams = _streams(args.partners)
        print(f'{"model":<16} {"publishing":<16} {"observations":<14} {"n":>5} {"mean":>8} '
              f'{"p50":>8} {"p99":>8} {"max":>8} (ms)')
        for model in args.model or ['default']:
            for per_obs in (True, False):
                res = _run(model, per_obs, streams)
                for label, v in res.items():
                    if v.size:
                        print(f'{Path(model).name:<16} '
                              f'{"per observation" if per_obs else "every 3rd":<16} '
                              f'{label:<14} {v.size:>5} {v.mean():8.3f} '
                              f'{np.percentile(v, 50):8.3f} {np.percentile(v, 99):8.3f} '
                              f'{v.max():8.2f}')
    finally:
        rclpy.shutdown()


if __name__ == '__main__':
    main()
