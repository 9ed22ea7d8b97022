"""GuardedInput on a bare rclpy node: a real subscription through InputSet.subscribe and the
``inputs`` status every node publishes (inputs_status / Diagnostics.add_inputs)."""
from __future__ import annotations

import math

import pytest

from node_harness import spin

import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from std_msgs.msg import Bool, Float64  # noqa: E402

from bip_ros.control.validation import ValidationError  # noqa: E402
from bip_ros.ros.diagnostics import Diagnostics, inputs_status  # noqa: E402
from bip_ros.ros.inputs import InputSet, bool_data  # noqa: E402
from bip_ros.ros.qos import RELIABLE_QOS  # noqa: E402


@pytest.fixture(scope='module', autouse=True)
def ros(ros_context):
    yield


@pytest.fixture
def nodes():
    dut, peer = rclpy.create_node('inputs_dut'), rclpy.create_node('inputs_peer')
    ex = SingleThreadedExecutor()
    ex.add_node(dut)
    ex.add_node(peer)
    yield dut, peer, ex
    for n in (dut, peer):
        ex.remove_node(n)
        n.destroy_node()


def positive(msg: Float64) -> float:
    if not math.isfinite(msg.data):
        raise ValidationError('nonfinite', f'{msg.data}')
    if msg.data <= 0:
        raise ValidationError('range', f'{msg.data} <= 0')
    return msg.data


def test_subscription_delivers_valid_messages_in_order_and_counts_the_rest(nodes):
    dut, peer, ex = nodes
    inputs, got, flags = InputSet(dut), [], []
    gi = inputs.subscribe(Float64, '/inputs_test/x', RELIABLE_QOS, validate=positive,
                          deliver=got.append)
    inputs.subscribe(Bool, '/inputs_test/flag', RELIABLE_QOS, validate=bool_data,
                     deliver=flags.append)
    pub = peer.create_publisher(Float64, '/inputs_test/x', RELIABLE_QOS)
    pub_flag = peer.create_publisher(Bool, '/inputs_test/flag', RELIABLE_QOS)
    assert spin(ex, 3.0, until=lambda: dut.count_publishers('/inputs_test/x') == 1
                and pub.get_subscription_count() == 1 and pub_flag.get_subscription_count() == 1)
    sent = [1.0, -1.0, 2.0, math.nan, 3.0, 0.0, 4.0]
    for v in sent:
        pub.publish(Float64(data=v))
        spin(ex, 0.02)
    pub_flag.publish(Bool(data=True))
    assert spin(ex, 3.0, until=lambda: gi.received == len(sent) and flags)
    assert got == [1.0, 2.0, 3.0, 4.0]
    assert flags == [True]
    level, text, values = inputs_status(inputs, extra_key=7)
    assert level == Diagnostics.WARN and text == '5 accepted, 3 dropped'
    assert values == {'received /inputs_test/flag': 1, 'accepted /inputs_test/flag': 1,
                      'received /inputs_test/x': 7, 'accepted /inputs_test/x': 4,
                      'drops /inputs_test/x:nonfinite': 1, 'drops /inputs_test/x:range': 2,
                      'drops total': 3, 'extra_key': 7}


def test_inputs_status_is_ok_without_drops_and_published_as_inputs(nodes):
    dut, peer, ex = nodes
    inputs = InputSet(dut)
    gi = inputs.add('/a', positive, lambda v: None)
    gi(Float64(data=1.0))
    assert inputs_status(inputs)[:2] == (Diagnostics.OK, '1 accepted, 0 dropped')
    diag = Diagnostics(dut, period_s=60.0)
    diag.add_inputs(inputs, extra=lambda: {'rate_hz': 2.5})
    seen = []
    peer.create_subscription(DiagnosticArray, '/diagnostics', seen.append, RELIABLE_QOS)
    spin(ex, 0.5, until=lambda: dut.count_subscribers('/diagnostics') >= 1)
    gi(Float64(data=-1.0))
    diag.publish()
    assert spin(ex, 3.0, until=lambda: seen)
    st = seen[-1].status[0]
    assert st.name == 'inputs_dut: inputs' and st.level == DiagnosticStatus.WARN
    assert {kv.key: kv.value for kv in st.values} == {
        'received /a': '2', 'accepted /a': '1', 'drops /a:range': '1', 'drops total': '1',
        'rate_hz': '2.5'}
    diag.destroy()
