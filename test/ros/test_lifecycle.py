"""Lifecycle of pam_driver and bip_node, driven from outside (in-process): no valve command
before activate, deactivate ramps to safe and holds, cleanup/shutdown vent and close, a failed
or raising transition ends vented; runtime.bring_up is what run() does with autostart."""
from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

from driver_harness import ReferenceFeed, driver_overrides
from node_harness import NodeRig, spin
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from bip_ros.sim.loopback_io import LoopbackValveIO
from bip_ros.params import MuscleSet
from bip_ros.ros.convert import joint_state, now_sec, sec_to_stamp
from bip_ros.ros.nodes.bip_node import BipNode
from bip_ros.ros.nodes.pam_driver import PamDriver
from bip_ros.ros.qos import RELIABLE_QOS, SENSOR_QOS
from bip_ros.ros.runtime import TransitionFailed, bring_up
from bip_ros.sim.plant import PlantParams

SUCCESS, FAILURE, ERROR = (TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE,
                           TransitionCallbackReturn.ERROR)
MUSCLES = MuscleSet.load()


@pytest.fixture(scope='module', autouse=True)
def ros(ros_context):
    yield


def lc_state(node) -> str:
    """The rclpy lifecycle state label ('unconfigured', 'inactive', 'active', 'finalized')."""
    return node._state_machine.current_state[1]


def loopback(**kw):
    return LoopbackValveIO(MUSCLES.names, PlantParams.load(), p0=MUSCLES.rest_pa,
                           safe_pa=MUSCLES.rest_pa, **kw)


class NanIO(LoopbackValveIO):
    """A device that answers but whose pressures are garbage."""

    def read_pressures(self):
        stamp, pa = super().read_pressures()
        pa[2] = math.nan
        return stamp, pa


class BrokenIO(LoopbackValveIO):
    """A device driver that raises something unexpected."""

    def read_pressures(self):
        raise RuntimeError('bus fault')


class Bench(ReferenceFeed, NodeRig):
    """A driver with autostart off (driven by the test), a reference publisher and a
    /pam/valve_command recorder on one executor."""

    def __init__(self, valve_io=None, backend='internal', **params):
        overrides = driver_overrides(autostart=False, backend=backend, **params)
        super().__init__(name='lifecycle_test')
        self.ref_pub = self.node.create_publisher(JointState, '/pam/reference', RELIABLE_QOS)
        self.sensor_pub = self.node.create_publisher(JointState, '/pam/sensor', SENSOR_QOS)
        self.valve_msgs = []
        self.node.create_subscription(JointState, '/pam/valve_command',
                                      self.valve_msgs.append, SENSOR_QOS)
        self.driver = self.add(PamDriver(valve_io, parameter_overrides=overrides))



def test_pam_driver_lifecycle_configure_activate_deactivate_cleanup_shutdown():
    io = loopback()
    b = Bench(io)
    d, rest = b.driver, MUSCLES.rest_pa
    try:
        # constructed: parameters only
        assert lc_state(d) == 'unconfigured' and d.loop is None and d.state_pub is None
        assert d.valve_io is None
        # configure: device open and checked, nothing commanded
        assert d.trigger_configure() == SUCCESS
        assert lc_state(d) == 'inactive' and d.valve_io is io and not d.loop.running
        spin(b.ex, 0.3)
        assert io.writes == 0 and d.valve_commands_sent == 0
        # activate: the loop runs and follows references
        assert d.trigger_activate() == SUCCESS and d.loop.running
        high = np.minimum(rest + 150000.0, MUSCLES.max_pa)
        assert b.follow(rest) and b.follow(high)
        assert io.writes > 0
        # deactivate: ramps to the safe pressure within the bound and keeps holding it;
        # references are no longer followed
        t0 = time.monotonic()
        assert d.trigger_deactivate() == SUCCESS
        bound = d.supervisor.time_to_safe_bound_s() + 0.2       # + ticks, a loaded machine
        assert spin(b.ex, bound + 5.0, until=lambda: np.allclose(d.limiter.output, rest,
                                                                 atol=1.0))
        print(f'\ndeactivate: at the safe pressure after {time.monotonic() - t0:.3f} s '
              f'(bound {bound:.3f} s)')
        assert lc_state(d) == 'inactive' and d.lifecycle_state == 'holding' and d.loop.running
        n_writes = io.writes
        b.publish_refs(high, 0.6)
        assert io.writes > n_writes                          # still regulating ...
        assert np.allclose(d.last_target, rest, atol=1.0)    # ... at the safe pressure
        assert not io.vented
        # activate again: follows again
        assert d.trigger_activate() == SUCCESS and b.follow(high)
        # deactivate + cleanup: vented, closed, loop stopped, topics gone
        assert d.trigger_deactivate() == SUCCESS
        assert d.trigger_cleanup() == SUCCESS
        assert lc_state(d) == 'unconfigured' and io.vented and io.closed
        assert not d.loop.running and d.state_pub is None
        n_sent = d.valve_commands_sent
        spin(b.ex, 0.1)
        assert d.valve_commands_sent == n_sent
        # configure again (the backend's own internal plant now), then shutdown from inactive
        assert d.trigger_configure() == SUCCESS and d.valve_io is not io
        io2 = d.valve_io
        assert d.trigger_shutdown() == SUCCESS
        assert lc_state(d) == 'finalized' and io2.vented and io2.closed and io2.writes == 0
    finally:
        b.close()


def test_pam_driver_sim_backend_waits_for_the_sensor_and_commands_nothing_before_activate():
    b = Bench(backend='sim', configure_timeout_s=0.5)
    d = b.driver
    try:
        assert d.trigger_configure() == FAILURE             # no sim_plant: no /pam/sensor
        assert '/pam/sensor' in d.transition_error and lc_state(d) == 'unconfigured'
        # with a plant publishing: configured, but no valve command until activate
        end = time.monotonic() + 0.5
        while time.monotonic() < end:                        # let discovery settle
            b.sensor_pub.publish(joint_state(MUSCLES.names, MUSCLES.rest_pa,
                                             sec_to_stamp(now_sec(b.node))))
            b.ex.spin_once(timeout_sec=0.005)
        stop = threading.Event()

        def feed():
            while not stop.wait(0.004):
                b.sensor_pub.publish(joint_state(MUSCLES.names, MUSCLES.rest_pa,
                                                 sec_to_stamp(now_sec(b.node))))
        th = threading.Thread(target=feed, daemon=True)
        th.start()
        try:
            assert d.trigger_configure() == SUCCESS, d.transition_error
            spin(b.ex, 0.4)
            assert b.valve_msgs == [] and d.valve_commands_sent == 0
            assert d.trigger_activate() == SUCCESS
            assert spin(b.ex, 2.0, until=lambda: len(b.valve_msgs) > 10)
        finally:
            stop.set()
            th.join(1.0)
    finally:
        b.close()


@pytest.mark.parametrize('io_cls,ret,needle', [(NanIO, FAILURE, 'no valid pressure'),
                                               (BrokenIO, ERROR, 'bus fault')])
def test_pam_driver_failed_or_raising_configure_ends_vented_and_unconfigured(io_cls, ret,
                                                                             needle):
    io = io_cls(MUSCLES.names, PlantParams.load(), p0=MUSCLES.rest_pa,
                safe_pa=MUSCLES.rest_pa)
    b = Bench(io, configure_timeout_s=0.3)
    d = b.driver
    try:
        assert d.trigger_configure() == ret
        assert needle in d.transition_error
        assert lc_state(d) == 'unconfigured'                 # on_error -> unconfigured
        assert io.vented and io.closed and io.writes == 0
        assert d.loop is None or not d.loop.running
        # it can be configured again (with the backend's own device)
        assert d.trigger_configure() == SUCCESS
    finally:
        b.close()


def test_pam_driver_exception_in_activate_ends_vented():
    io = loopback()
    b = Bench(io)
    d = b.driver
    try:
        assert d.trigger_configure() == SUCCESS

        def boom():
            raise RuntimeError('thread start failed')
        d.loop.start = boom
        assert d.trigger_activate() == ERROR
        assert lc_state(d) == 'unconfigured' and io.vented and io.closed and io.writes == 0
        assert 'thread start failed' in d.transition_error
    finally:
        b.close()


def test_bring_up_drives_autostart_nodes_and_reports_a_failure():
    d = PamDriver(parameter_overrides=[Parameter('backend', value='internal')])
    try:
        assert lc_state(d) == 'unconfigured'
        assert bring_up(d) and lc_state(d) == 'active' and d.loop.running
    finally:
        d.close()
        d.destroy_node()
    assert lc_state(d) == 'finalized' and d.valve_io.vented and not d.loop.running
    bad = PamDriver(NanIO(MUSCLES.names, PlantParams.load(), p0=MUSCLES.rest_pa),
                    parameter_overrides=[Parameter('backend', value='internal'),
                                         Parameter('configure_timeout_s', value=0.2)])
    try:
        with pytest.raises(TransitionFailed) as exc:
            bring_up(bad)
        assert exc.value.logged and 'no valid pressure' in str(exc.value)
    finally:
        bad.close()
        bad.destroy_node()
    off = PamDriver(parameter_overrides=[Parameter('autostart', value=False)])
    try:
        assert not bring_up(off) and lc_state(off) == 'unconfigured'
    finally:
        off.close()
        off.destroy_node()


def test_bip_node_is_driven_from_outside(tmp_path):
    rig = NodeRig(name='bip_lifecycle_test')
    active = []
    # latched, and deep enough that the True of a short interaction is not overwritten by
    # its False before the executor takes it (LATCHED_QOS keeps 1)
    latched_10 = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
    rig.node.create_subscription(Bool, '/bip/active', lambda m: active.append(m.data),
                                 latched_10)
    bip = rig.add(BipNode(parameter_overrides=[Parameter('autostart', value=False)]))
    ex = rig.ex
    try:
        assert lc_state(bip) == 'unconfigured' and bip.filter is None
        assert not bring_up(bip) and lc_state(bip) == 'unconfigured'   # autostart off
        assert bip.trigger_configure() == SUCCESS and bip.filter is not None
        assert bip.trigger_activate() == SUCCESS
        assert spin(ex, 2.0, until=lambda: active and active[-1] is False)
        # ~/start with no hand: starts, then the tracking timeout ends it (core rules)
        res = bip._srv_start(Trigger.Request(), Trigger.Response())
        assert res.success and bip.active
        # wait for the interaction's own True and False, not the False of the activation
        # (the start and its tracking timeout can come within the same millisecond)
        assert spin(ex, 3.0, until=lambda: not bip.active and True in active
                    and active[-1] is False)
        assert bip.interaction.last_event.reason.value == 'tracking timeout'
        assert True in active and bip.interactions == 1
        assert bip.trigger_deactivate() == SUCCESS and lc_state(bip) == 'inactive'
        assert bip.trigger_cleanup() == SUCCESS and bip.filter is None
    finally:
        rig.close()
    missing = tmp_path / 'missing.npz'
    auto = BipNode(parameter_overrides=[Parameter('model_path', value=str(missing))])
    try:
        assert lc_state(auto) == 'unconfigured'           # the constructor drives nothing
        with pytest.raises(TransitionFailed) as exc:
            bring_up(auto)
        assert exc.value.logged and str(missing) in str(exc.value)
        assert lc_state(auto) == 'unconfigured'
    finally:
        auto.close()
        auto.destroy_node()
    ok = BipNode()
    try:
        assert bring_up(ok) and lc_state(ok) == 'active' and not ok.active
    finally:
        ok.close()
        ok.destroy_node()
