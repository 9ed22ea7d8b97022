"""Issue 10, item 2, as processes: sim_plant + pam_driver (backend sim) held at max by a test
publisher; SIGKILL the driver; sim_plant's device-side watchdog brings every muscle back
within 15 kPa of rest in <= 0.5 s of plant time after the driver's last valve command.

Plant time, not wall time: sim_plant stamps every /pam/sensor sample; a gap between two
samples longer than the plant's step cap (0.05 s, a CPU stall of that process) advances the
plant by at most 0.05 s, so the excess of such gaps is subtracted.
"""
from __future__ import annotations

import os
import threading
import time

import numpy as np
import pytest

from bip_ros.graph.processes import Graph
from bip_ros.params import MuscleSet

pytestmark = pytest.mark.graph
REST_TOL_PA = 15_000.0
MUSCLES = MuscleSet.load()


def test_sigkill_of_the_driver_at_max_vents_the_plant(ros_context, tmp_path):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from bip_ros.ros.convert import joint_state, now_sec, sec_to_stamp, stamp_to_sec
    from bip_ros.ros.qos import RELIABLE_QOS, SENSOR_QOS

    m = MUSCLES
    graph = Graph(domain_id=int(os.environ['ROS_DOMAIN_ID']), log_dir=tmp_path)
    node = rclpy.create_node('safety_kill_test')
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    lock = threading.Lock()
    sensor: list[tuple[float, np.ndarray]] = []
    valve: list[float] = []

    def on_sensor(msg):
        with lock:
            sensor.append((stamp_to_sec(msg.header.stamp), np.array(msg.position)))

    def on_valve(msg):
        with lock:
            valve.append(stamp_to_sec(msg.header.stamp))

    node.create_subscription(JointState, '/pam/sensor', on_sensor, SENSOR_QOS)
    node.create_subscription(JointState, '/pam/valve_command', on_valve, SENSOR_QOS)
    ref_pub = node.create_publisher(JointState, '/pam/reference', RELIABLE_QOS)

    def spin_publishing(seconds, until=None):
        end, nxt = time.monotonic() + seconds, 0.0
        while time.monotonic() < end:
            if time.monotonic() >= nxt:
                ref_pub.publish(joint_state(m.names, m.max_pa, sec_to_stamp(now_sec(node))))
                nxt = time.monotonic() + 0.1
            ex.spin_once(timeout_sec=0.01)
            if until is not None and until():
                return True
        return until is None

    def at_max():
        with lock:
            return bool(sensor) and np.all(sensor[-1][1] > m.max_pa - 20e3)

    try:
        graph.start('sim_plant')
        graph.start('pam_driver', {'backend': 'sim'})
        assert spin_publishing(90.0, until=at_max), 'the driver never brought the plant to max'
        spin_publishing(0.5)
        graph.kill('pam_driver')
        t_kill = time.monotonic()
        end = t_kill + 5.0
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
        with lock:
            last_cmd = max(valve)
            rows = [(t, v) for t, v in sensor if t > last_cmd]
        near = [t for t, v in rows if np.all(np.abs(v - m.rest_pa) <= REST_TOL_PA)]
        assert near, 'the plant never came back to rest after the driver died'
        stamps = np.array([t for t, _ in rows if t <= near[0]])
        stall = float(np.sum(np.maximum(np.diff(np.r_[last_cmd, stamps]) - 0.05, 0.0)))
        took = near[0] - last_cmd - stall
        print(f'\nSIGKILL pam_driver at max: within {REST_TOL_PA:.0f} Pa of rest {took:.3f} s '
              f'(plant time) after its last valve command ({stall:.3f} s of stalls removed)')
        assert took <= 0.5
        # and it stays there
        assert np.all(np.abs(rows[-1][1] - m.rest_pa) <= REST_TOL_PA)
    finally:
        graph.stop()
        ex.remove_node(node)
        node.destroy_node()
        ex.shutdown()
