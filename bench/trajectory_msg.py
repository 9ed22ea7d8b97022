#!/usr/bin/env python3
"""Cost of one /bip/trajectory: filter step, roll-out, message build, serialize, deserialize.

Compares a naive point-by-point JointTrajectory build with ``common.TrajectoryBuilder`` at
100 points (bip_node's default: 0.1 s spacing, 10 s cap) and 300 points, and times the whole
per-observation path of bip_node on the bundled model (assimilate + roll-out + build).

    python bench/trajectory_msg.py [--reps 300]
"""
import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

try:
    from builtin_interfaces.msg import Duration, Time  # noqa: E402
    from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402
except ImportError as exc:
    sys.exit(f'trajectory_msg.py: needs ROS 2 (rclpy, trajectory_msgs) importable: {exc}; '
             'source the ROS 2 setup script first')

from bip_ros import paths  # noqa: E402
from bip_ros.core.filter import BipFilter  # noqa: E402
from bip_ros.core.model import BipModel  # noqa: E402
from bip_ros.ros.convert import TrajectoryBuilder  # noqa: E402


def naive(names, times, pos, stamp):
    msg = JointTrajectory()
    msg.header.stamp = stamp
    msg.joint_names = list(names)
    for t, row in zip(times, pos):
        p = JointTrajectoryPoint()
        p.positions = [float(x) for x in row]
        p.time_from_start = Duration(sec=int(t), nanosec=int((t - int(t)) * 1e9))
        msg.points.append(p)
    return msg


def ms(fn, reps):
    out = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t0) * 1e3)
    a = np.array(out)
    return f'{a.mean():7.3f} {np.percentile(a, 50):7.3f} {np.percentile(a, 99):7.3f}'


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--reps', type=int, default=300)
    args = ap.parse_args()
    names = [f'muscle_{i}' for i in range(27)]
    stamp = Time(sec=1, nanosec=0)
    print(f'{"ms per message (mean p50 p99)":<44} {"mean":>7} {"p50":>7} {"p99":>7}')
    for n in (100, 300):
        times = np.arange(n) * 0.1
        pos = np.random.default_rng(0).uniform(1e5, 5e5, (n, 27))
        builder = TrajectoryBuilder(names)
        print(f'{f"naive build + serialize + deserialize, {n} pts":<44} ' + ms(
            lambda: deserialize_message(serialize_message(naive(names, times, pos, stamp)),
                                        JointTrajectory), args.reps))
        print(f'{f"TrajectoryBuilder + ser. + deser., {n} pts":<44} ' + ms(
            lambda: deserialize_message(serialize_message(builder.build(times, pos, stamp)),
                                        JointTrajectory), args.reps))
    model = BipModel.load(paths.default_model_path())
    filt = BipFilter(model)
    builder = TrajectoryBuilder(model.controlled_names)
    y = model.mean_trajectory(300)[:, model.observed_idx]
    k = [0]

    def per_observation():
        filt.assimilate(y[k[0] % 300], 1 / 30)
        k[0] += 1
        if k[0] % 300 == 0:
            filt.reset()
        r = filt.rollout(time_step=0.1)
        builder.build(r.times[:100], r.controlled[:100], stamp)
    print(f'{"bip_node path: assimilate + roll-out + build":<44} ' + ms(per_observation,
                                                                         args.reps))


if __name__ == '__main__':
    main()
