"""Issue 10, item 2, as processes: 14 SIGSTOP/SIGCONT cycles of pam_driver (backend sim) while a
test publisher holds a reference half-way to max. Each stop longer than sim_plant's
``command_timeout_s`` lets the device watchdog vent the plant towards rest; after each SIGCONT
the driver must bring the plant back to the reference (it follows again: no latched e-stop, no
plant-check trip from the vent it did not command, no dead reference subscription) within a
bound, or the test prints the driver's last /diagnostics saying why.

The bound, RESUME_BOUND_S = 10 s, is the driver's own worst case plus room for CPU steal:
a subscription that stopped delivering is recreated after ``reference_resubscribe_s`` (2 s)
checked every period/4 (0.5 s); then ``recover_hold_s`` (0.5 s) without faults, the rate-limited
travel from rest to the reference (<= 0.25 s at 1 MPa/s) and the plant's lag (<= 0.4 s);
3.65 s in all, and the rest (6.35 s) for a 2-core machine shared by several test sessions
(DDS discovery and delivery stall for seconds there). Before this issue one cycle in 14 left the
reference subscription dead for > 50 s with nothing reporting it.

The refill after each SIGCONT is rate-limited (the driver re-seeds its command from the
measured pressures after a tick gap longer than the device timeout, docs/SAFETY.md): over any
50 ms of sim_plant's own stamps the measured pressure rises at most RISE_BOUND = 2.5 x each
muscle's rate limit. An ordinary rate-limited step rises up to ~2.25 x in the ROS bench
(test/ros/test_safety_sensor.py: the PID leads the ramp, DDS adds loop delay); noise adds
0.14 x. Before the re-seed the plant refilled at its 4 MPa/s fill limit (seen: back at the
reference 0.09 s after a 2.5 s stop, ~4 x).

Not following within the bound is accepted only when the driver says why in ``/diagnostics``
(reference stale, and resubscribed / cannot recover); the test then recreates its own writer
and requires the driver to follow it. Seen once in 3 runs here: the driver resubscribed 7 times
in 14 s and stayed stale, so the dead link was on the writer's side (the peer's reliable
publisher), which the reader cannot repair.
"""
from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import pytest

from bip_ros.graph.processes import Graph
from bip_ros.params import MuscleSet

pytestmark = pytest.mark.graph
M = MuscleSet.load()
TOL_PA = 15_000.0
RESUME_BOUND_S = 10.0
RISE_BOUND = 2.5
#: stop durations (s): below and above the device watchdog (0.1 s), the reference timeout
#: (0.3 s) and the resubscribe period (2 s)
STOPS_S = (0.05, 0.2, 0.5, 1.0, 0.1, 2.5, 0.3, 0.8, 0.05, 1.5, 0.4, 3.0, 0.15, 0.6)


def _rise_ratio(rows, window_s: float = 0.05) -> float:
    """Largest rise of the measured pressure over ``window_s`` of the samples' stamps, as a
    multiple of each muscle's rate limit (0 with too few samples)."""
    if len(rows) < 2:
        return 0.0
    t = np.array([r[0] for r in rows])
    meas = np.array([r[1] for r in rows])
    j = np.searchsorted(t, t + window_s)
    k = j < t.size
    if not k.any():
        return 0.0
    slope = (meas[j[k]] - meas[k]) / (t[j[k]] - t[k])[:, None]
    return float(np.max(slope / M.max_rate_pa_s))


def test_fourteen_sigstop_sigcont_cycles_of_the_driver_each_resume(ros_context, tmp_path):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from bip_ros.ros.convert import joint_state, now_sec, sec_to_stamp, stamp_to_sec
    from bip_ros.ros.qos import RELIABLE_QOS, SENSOR_QOS

    assert len(STOPS_S) == 14
    target = M.rest_pa + 0.5 * (M.max_pa - M.rest_pa)
    graph = Graph(domain_id=int(os.environ['ROS_DOMAIN_ID']), log_dir=tmp_path)
    node = rclpy.create_node('sigstop_test')
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    lock = threading.Lock()
    last = {'sensor': None, 'diag': {}}
    samples: list[tuple] = []       # (sim_plant's stamp, measured)

    def on_sensor(msg):
        with lock:
            last['sensor'] = np.array(msg.position)
            samples.append((stamp_to_sec(msg.header.stamp), last['sensor']))

    def on_diag(msg):
        with lock:
            for s in msg.status:
                if s.name.startswith('pam_driver'):
                    last['diag'][s.name] = s.message

    node.create_subscription(JointState, '/pam/sensor', on_sensor, SENSOR_QOS)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
    pubs = [node.create_publisher(JointState, '/pam/reference', RELIABLE_QOS)]
    nxt = [0.0]

    def spin(seconds, until=None):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if time.monotonic() >= nxt[0]:
                pubs[0].publish(joint_state(M.names, target, sec_to_stamp(now_sec(node))))
                nxt[0] = time.monotonic() + 0.1
            ex.spin_once(timeout_sec=0.01)
            if until is not None and until():
                return True
        return until is None

    def following():
        with lock:
            s = last['sensor']
        return s is not None and bool(np.all(np.abs(s - target) <= TOL_PA))

    def vented():
        with lock:
            s = last['sensor']
        return s is not None and bool(np.any(target - s > 3 * TOL_PA))

    driver = None
    try:
        graph.start('sim_plant')
        driver = graph.start('pam_driver', {'backend': 'sim'})
        assert spin(120.0, until=following), 'the driver never reached the reference'
        resumed, vents, reported, rises = [], 0, [], []
        for i, stop_s in enumerate(STOPS_S):
            spin(0.3)
            driver.proc.send_signal(signal.SIGSTOP)
            spin(stop_s)
            vents += vented()
            driver.proc.send_signal(signal.SIGCONT)
            t0, t_cont = time.monotonic(), now_sec(node)
            ok = spin(RESUME_BOUND_S, until=following)
            took = time.monotonic() - t0
            resumed.append(took)
            if not ok:
                with lock:
                    safety = last['diag'].get('pam_driver: safety', '')
                    why = '\n  '.join(f'{k}: {v}' for k, v in sorted(last['diag'].items()))
                # not following: the driver must say why (stale reference, and that it
                # resubscribed or cannot), else this is the silent stall of the issue
                assert 'reference stale' in safety and ('resubscribed' in safety or
                                                        'cannot recover' in safety), \
                    (f'cycle {i + 1} (stopped {stop_s} s): not following {RESUME_BOUND_S} s '
                     f'after SIGCONT and not reported; the driver says:\n  {why}')
                reported.append((i + 1, safety))
                # the driver resubscribed; a new writer on the peer's side must be followed
                node.destroy_publisher(pubs[0])
                pubs[0] = node.create_publisher(JointState, '/pam/reference', RELIABLE_QOS)
                assert spin(RESUME_BOUND_S, until=following), f'cycle {i + 1}: {why}'
            spin(0.1)
            with lock:
                rows = [r for r in samples if r[0] >= t_cont - 0.05]
                samples.clear()
            rises.append(_rise_ratio(rows))
        print(f'\n14 SIGSTOP/SIGCONT cycles of pam_driver: back at the reference after '
              f'{", ".join(f"{t:.2f}" for t in resumed)} s (worst {max(resumed):.2f} s, bound '
              f'{RESUME_BOUND_S:g} s); the device watchdog had vented the plant in {vents} of '
              f"the stops; not following but reported (the peer's writer recreated) in "
              f'{len(reported)}: {reported}; worst rise after SIGCONT '
              f'{", ".join(f"{r:.2f}" for r in rises)} x the rate limit (bound {RISE_BOUND})')
        assert max(rises) <= RISE_BOUND
        assert vents >= 5          # the long stops did vent: the resumptions were real
        assert driver.proc.poll() is None
        with lock:
            sensor_status = next((v for k, v in last['diag'].items() if 'sensor' in k), '')
        assert 'distrusted' not in sensor_status, sensor_status
    finally:
        if driver is not None and driver.proc.poll() is None:
            driver.proc.send_signal(signal.SIGCONT)
        graph.stop()
        ex.remove_node(node)
        node.destroy_node()
        ex.shutdown()
