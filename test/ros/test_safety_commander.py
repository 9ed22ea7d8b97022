"""One commander (issue 10 item 3): a second publisher on ``/pam/reference`` (driver) or
``/bip/trajectory`` (smoother) is a fault whatever its stamps -- ramp to safe, diagnostics
name both publishers; an e-stop reset and safety-parameter changes are operator actions (a
plain ``/pam_driver/reset_estop`` call or ``set_parameters`` from a peer is refused; after
``bip-ros operator`` writes the token they work)."""
from __future__ import annotations

import threading
import time

import numpy as np
import pytest
import rclpy

from driver_harness import ReferenceFeed, driver_overrides
from node_harness import NodeRig, call, spin
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from bip_ros.cli.main import main as cli
from bip_ros.control.operator import write_token
from bip_ros.control.watchdog import SafetyState
from bip_ros.params import MuscleSet
from bip_ros.ros.convert import joint_state, now_sec, sec_to_stamp
from bip_ros.ros.diagnostics import Diagnostics
from bip_ros.ros.nodes.pam_driver import PamDriver
from bip_ros.ros.nodes.smoother import Smoother
from bip_ros.ros.qos import COMMAND_QOS, RELIABLE_QOS

SUCCESS = TransitionCallbackReturn.SUCCESS
MUSCLES = MuscleSet.load()


@pytest.fixture(scope='module', autouse=True)
def ros(ros_context):
    yield


class Bench(ReferenceFeed, NodeRig):
    """An active driver (internal backend), the graph's reference publisher (the test node)
    and an attacker node with its own publisher, on one executor."""

    def __init__(self, token_path):
        super().__init__(name='commander_test')
        self.ref_pub = self.node.create_publisher(JointState, '/pam/reference', RELIABLE_QOS)
        self.attacker = self.add(rclpy.create_node('attacker'))
        self.bad_pub = None
        self.token = token_path
        self.driver = self.add(PamDriver(parameter_overrides=driver_overrides(
            autostart=False, operator_token_path=str(token_path))))
        self.targets = []
        self.driver.tick_hook = lambda now, target, cmd, state: self.targets.append(target)
        assert self.driver.trigger_configure() == SUCCESS
        assert self.driver.trigger_activate() == SUCCESS

    def publish(self, values, seconds, attack=None):
        """References at 10 Hz; with ``attack``, the attacker's stamped 40 ms ahead."""
        end, nxt = time.monotonic() + seconds, 0.0
        while time.monotonic() < end:
            if time.monotonic() >= nxt:
                now = now_sec(self.node)
                self.ref_pub.publish(joint_state(MUSCLES.names, values, sec_to_stamp(now)))
                if attack is not None:
                    self.bad_pub.publish(joint_state(MUSCLES.names, attack,
                                                     sec_to_stamp(now + 0.04)))
                nxt = time.monotonic() + 0.1
            self.ex.spin_once(timeout_sec=0.005)


@pytest.fixture
def bench(tmp_path):
    b = Bench(tmp_path / 'operator' / 'operator_token')
    yield b
    b.close()


def test_second_reference_publisher_latches_the_estop_and_is_named(bench):
    d, rest = bench.driver, MUSCLES.rest_pa
    assert bench.follow(rest)
    assert d._diag_commander()[0] == Diagnostics.OK               # one publisher
    bench.targets.clear()
    bench.bad_pub = bench.attacker.create_publisher(JointState, '/pam/reference', RELIABLE_QOS)
    bench.publish(rest, 1.5, attack=MUSCLES.max_pa)
    assert d.supervisor.state is SafetyState.ESTOP
    level, text, vals = d._diag_commander()
    print(f'\ncommander diagnostics: {text}')
    assert level == Diagnostics.ERROR and 'attacker' in text and 'commander_test' in text
    assert 'second commander' in '; '.join(d.supervisor.faults(time.monotonic()))
    excess = max(float(np.max(t - rest)) for t in bench.targets)
    print(f'worst target above the real reference while attacked: {excess:.1f} Pa')
    assert excess <= 1.0                                     # never followed the attacker
    print(f'drops: {d.drops.counts}')
    assert any('commander' in str(k) and n > 0 for k, n in d.drops.counts.items())


def test_reset_estop_needs_the_operator_token(bench):
    d, rest = bench.driver, MUSCLES.rest_pa
    reset = bench.node.create_client(Trigger, '/pam_driver/reset_estop')
    estop = bench.node.create_client(Trigger, '/pam_driver/estop')
    assert bench.follow(rest)
    assert call(bench.ex, estop, Trigger.Request()).success
    bench.publish(rest, 0.4)
    res = call(bench.ex, reset, Trigger.Request())            # a plain call from a peer
    print(f'\nplain reset: {res.message}')
    assert not res.success and 'operator' in res.message
    assert d.supervisor.state is SafetyState.ESTOP
    for _ in range(5):
        write_token(bench.token)
        bench.publish(rest, 0.4)
        res = call(bench.ex, reset, Trigger.Request())
        if res.success:
            break
    assert res.success, res.message
    assert not bench.token.exists()                           # one reset per token
    assert bench.follow(rest, timeout=8.0)
    # while a second publisher is there, even the operator cannot reset
    bench.bad_pub = bench.attacker.create_publisher(JointState, '/pam/reference', RELIABLE_QOS)
    bench.publish(rest, 0.5, attack=rest)
    write_token(bench.token)
    res = call(bench.ex, reset, Trigger.Request())
    assert not res.success and 'publishers on /pam/reference' in res.message


def test_safety_parameters_need_the_operator_token(bench):
    d = bench.driver
    for name, value in (('ramp_time_s', 60.0), ('reference_timeout_s', 10.0), ('kp', 100.0)):
        res = d.set_parameters([Parameter(name, value=value)])[0]
        assert not res.successful and 'operator' in res.reason, res.reason
    assert d.supervisor.ramp_time_s == 0.5 and d.supervisor.reference.timeout_s == 0.3
    write_token(bench.token)
    assert d.set_parameters([Parameter('ramp_time_s', value=2.0)])[0].successful
    assert d.supervisor.ramp_time_s == 2.0


def test_operator_command_resets_the_estop(bench, capsys):
    d, rest = bench.driver, MUSCLES.rest_pa
    assert bench.follow(rest)
    d._on_estop(Trigger.Request(), Trigger.Response())
    stop = threading.Event()

    def feed():
        while not stop.is_set():
            bench.publish(rest, 0.1)

    args = ['operator', 'reset-estop', '--token-path', str(bench.token), '--timeout', '10']
    thread = threading.Thread(target=feed, daemon=True)
    thread.start()
    try:
        time.sleep(0.5)
        code = 2
        for _ in range(3):
            code = cli(args)
            if code == 0:
                break
    finally:
        stop.set()
        thread.join(5.0)
    out = capsys.readouterr()
    assert code == 0, out.err
    assert d.supervisor.state is not SafetyState.ESTOP and not bench.token.exists()


def test_second_trajectory_publisher_sends_the_smoother_to_rest():
    rig = NodeRig(name='smoother_commander_test')
    s = rig.add(Smoother())
    try:
        rig.node.create_publisher(JointTrajectory, '/bip/trajectory', COMMAND_QOS)
        spin(rig.ex, 0.5)
        assert not s.commander.fault
        other = rig.add(rclpy.create_node('attacker_traj'))
        other.create_publisher(JointTrajectory, '/bip/trajectory', COMMAND_QOS)
        assert spin(rig.ex, 2.0, until=lambda: s.mode.startswith('rest: 2 publishers'))
        level, text, vals = s._diag()
        print(f'\nsmoother: {text}')
        assert level == Diagnostics.ERROR and 'attacker_traj' in text
        assert 'smoother_commander_test' in text
        assert np.allclose(s.last_reference, MUSCLES.rest_pa)
    finally:
        rig.close()
