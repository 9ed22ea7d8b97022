"""bip_node never dies from a transition or a parameter (issue 10 item 5): an invalid lifecycle
transition over ``~/change_state`` is refused with a reason (the node keeps spinning), every
list parameter is length- and range-checked, and shutdown clears ``/bip/active``."""
from __future__ import annotations

import pytest

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from node_harness import NodeRig, call, spin
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from bip_ros.ros.nodes.bip_node import BipNode
from bip_ros.ros.qos import LATCHED_QOS

SUCCESS = TransitionCallbackReturn.SUCCESS


@pytest.fixture(scope='module', autouse=True)
def ros(ros_context):
    yield


def change(rig, client, transition_id=0, label=''):
    req = ChangeState.Request()
    req.transition = Transition(id=transition_id, label=label)
    return call(rig.ex, client, req).success


@pytest.mark.parametrize('executor', ['single', 'events'])
def test_invalid_transitions_are_refused_and_the_node_stays_up(executor):
    rig = NodeRig(name='bip_transitions_test')
    if executor == 'events':
        from rclpy.experimental import EventsExecutor
        rig.ex.remove_node(rig.node)
        rig.ex = EventsExecutor()
        rig.ex.add_node(rig.node)
    bip = rig.add(BipNode(parameter_overrides=[Parameter('autostart', value=False)]))
    client = rig.node.create_client(ChangeState, '/bip_node/change_state')
    try:
        assert change(rig, client, Transition.TRANSITION_CONFIGURE)
        assert change(rig, client, Transition.TRANSITION_ACTIVATE)
        # configure while active, cleanup while active, a label that does not exist
        assert not change(rig, client, Transition.TRANSITION_CONFIGURE)
        assert not change(rig, client, Transition.TRANSITION_CLEANUP)
        assert not change(rig, client, label='explode')
        assert bip._state_machine.current_state[1] == 'active'
        assert change(rig, client, label='shutdown')
        # anything after shutdown
        for tid in (Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_ACTIVATE,
                    Transition.TRANSITION_CLEANUP, Transition.TRANSITION_ACTIVE_SHUTDOWN):
            assert not change(rig, client, tid)
        assert bip._state_machine.current_state[1] == 'finalized'
    finally:
        rig.close()


def test_shutdown_clears_bip_active():
    rig = NodeRig(name='bip_shutdown_test')
    seen = []
    rig.node.create_subscription(Bool, '/bip/active', lambda m: seen.append(m.data),
                                 LATCHED_QOS)
    bip = rig.add(BipNode(parameter_overrides=[Parameter('autostart', value=False),
                                               Parameter('tracking_timeout_s', value=10.0)]))
    try:
        assert bip.trigger_configure() == SUCCESS and bip.trigger_activate() == SUCCESS
        assert bip._srv_start(Trigger.Request(), Trigger.Response()).success
        assert spin(rig.ex, 3.0, until=lambda: seen and seen[-1] is True)
        assert bip.trigger_shutdown() == SUCCESS
        assert spin(rig.ex, 3.0, until=lambda: seen[-1] is False), seen
    finally:
        rig.close()


@pytest.mark.parametrize('name,value', [
    ('workspace_min_xyz', [0.0, 0.0]),                 # length
    ('workspace_max_xyz', [1.0, 1.0, 1.0, 1.0]),
    ('workspace_min_xyz', [3.0, 0.0, 0.0]),            # min above max on x: empty box
    ('workspace_max_xyz', [1e300, 1.0, 1.0]),          # range
])
def test_list_parameters_are_length_and_range_checked(name, value):
    rig = NodeRig(name='bip_param_test')
    bip = rig.add(BipNode(parameter_overrides=[Parameter('autostart', value=False)]))
    try:
        before = list(bip.get_parameter(name).value)
        res = bip.set_parameters([Parameter(name, value=value)])[0]
        assert not res.successful and name in res.reason
        assert list(bip.get_parameter(name).value) == before
        # a reconfigure and hand samples afterwards still work
        assert bip.trigger_configure() == SUCCESS and bip.trigger_activate() == SUCCESS
        spin(rig.ex, 0.2)
    finally:
        rig.close()
