"""Issue 10, items 1 and 2, through the nodes (in-process): the driver's valve command and the
muscle pressure stay at or below max on a step to max (backend internal); the device-side
watchdog is armed (or its absence reported); sim_plant vents to rest when the valve commands
stop (the driver died); ``use_sim_time`` is refused; faults are reported with their duration;
a stale reference subscription is recreated while someone publishes.

No wall-clock assertions: times are plant time or counted by the nodes themselves.
"""
from __future__ import annotations

import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from driver_harness import ReferenceFeed, driver_overrides
from node_harness import NodeRig
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from bip_ros.control.watchdog import SafetyState
from bip_ros.params import MuscleSet
from bip_ros.ros.convert import joint_state, now_sec, sec_to_stamp
from bip_ros.ros.diagnostics import Diagnostics
from bip_ros.ros.nodes.pam_driver import PamDriver
from bip_ros.ros.nodes.sim_plant import SimPlant
from bip_ros.ros.qos import COMMAND_QOS, RELIABLE_QOS
from bip_ros.ros.runtime import StartupError
from bip_ros.sim.loopback_io import LoopbackValveIO
from bip_ros.sim.plant import PlantParams

MUSCLES = MuscleSet.load()


@pytest.fixture(scope='module', autouse=True)
def ros(ros_context):
    yield


class DriverRig(ReferenceFeed, NodeRig):
    """An internal-backend driver, a /pam/reference publisher and a per-tick record of the
    valve command and the plant's true and measured pressures (from the control thread)."""

    def __init__(self, valve_io=None, **params):
        overrides = driver_overrides(**{'ramp_time_s': None, **params})   # the default ramp
        self.driver = PamDriver(valve_io=valve_io, parameter_overrides=overrides)
        super().__init__(name='safety_limits_test')
        self.ref_pub = self.node.create_publisher(JointState, '/pam/reference', RELIABLE_QOS)
        self.add(self.driver)
        self.rows: list[tuple] = []
        self._lock = threading.Lock()
        self.driver.tick_hook = self._hook

    def _hook(self, now, target, cmd, state):
        io = self.driver.valve_io
        with self._lock:
            self.rows.append((cmd.copy(), io.plant.true_pressure, io._meas.copy(), state))

    def follow_until_ok(self, values, timeout=8.0):
        return super().follow_until_ok(values, timeout)


@pytest.fixture
def driver_rig(request, make_rig):
    return make_rig(cls=DriverRig, **getattr(request, 'param', {}))


def test_step_to_max_through_the_driver_never_exceeds_the_limit(driver_rig):
    r, m = driver_rig, MUSCLES
    assert r.follow_until_ok(m.rest_pa)
    r.publish_refs(m.max_pa, 2.5)
    # a CPU stall on a loaded machine may trip a watchdog for a moment (ramp, then recovery at
    # the rate limit): give it the time to get up again
    if r.driver.supervisor.state is not SafetyState.OK or r.driver.loop.stats.overruns:
        assert r.follow_until_ok(m.max_pa)
        r.publish_refs(m.max_pa, 1.5)
    with r._lock:
        rows = list(r.rows)
    cmd = np.array([x[0] for x in rows])
    true = np.array([x[1] for x in rows])
    meas = np.array([x[2] for x in rows])
    sigma = PlantParams.load().sensor_noise_std_pa
    print(f'\ndriver (internal) rest -> max: worst valve command - max '
          f'{np.max(cmd - m.max_pa):+.0f} Pa, true - max {np.max(true - m.max_pa):+.0f} Pa, '
          f'measured - max {np.max(meas - m.max_pa):+.0f} Pa over {len(rows)} ticks')
    assert np.all(cmd <= m.max_pa + 1e-6)
    assert np.max(true - m.max_pa) <= 1e-6
    assert np.max(meas - m.max_pa) <= 3 * sigma
    assert np.all(np.max(true, axis=0) - m.max_pa > -20e3)     # it did go up to the limit
    assert SafetyState.ESTOP not in {x[3] for x in rows}
    assert r.driver.device_watchdog.startswith('armed')
    assert r.driver._diag_device()[0] == Diagnostics.OK


class NoWatchdogIO(LoopbackValveIO):
    """A device without a command watchdog (the ValveIO default)."""

    def set_command_timeout(self, seconds):
        return False


def test_a_device_without_a_watchdog_is_reported(make_rig):
    io = NoWatchdogIO(MUSCLES.names, PlantParams.load(), p0=MUSCLES.rest_pa,
                      safe_pa=MUSCLES.rest_pa)
    r = make_rig(cls=DriverRig, valve_io=io)
    level, text, _ = r.driver._diag_device()
    assert level == Diagnostics.WARN and text.startswith('not supported by NoWatchdogIO')


def test_faults_are_reported_with_their_duration(driver_rig):
    r, d = driver_rig, driver_rig.driver
    r.spin(1.0)                                          # no reference at all
    level, text, vals = d._diag_safety()
    assert level == Diagnostics.WARN
    assert text.startswith(('safe for', 'ramp_to_safe for')) and 'reference stale' in text
    assert vals['state_for_s'] > 0.0
    d.supervisor.trigger_estop('test')
    r.spin(0.1)
    level, text, _ = d._diag_safety()
    assert level == Diagnostics.ERROR and 'e-stop latched (test)' in text


@pytest.mark.parametrize('driver_rig', [{'reference_resubscribe_s': 0.3}], indirect=True)
def test_a_stale_reference_subscription_is_recreated_or_reported(driver_rig):
    r, d = driver_rig, driver_rig.driver
    assert r.follow_until_ok(MUSCLES.rest_pa)
    first = d._ros['reference_sub']
    r.spin(1.5, until=lambda: d.resubscribed >= 1)       # publisher alive, silent
    assert d.resubscribed >= 1 and d._ros['reference_sub'] is not first
    assert d.reference_link.startswith('resubscribed')
    assert r.follow_until_ok(MUSCLES.rest_pa)            # the new subscription delivers
    r.node.destroy_publisher(r.ref_pub)
    r.spin(3.0, until=lambda: d.reference_link.startswith('cannot'))
    assert d.reference_link.startswith('cannot recover: no publisher')
    assert 'cannot recover' in d._diag_safety()[1]


def test_use_sim_time_is_refused_at_start_and_at_run_time(make_rig):
    for cls in (PamDriver, SimPlant):
        with pytest.raises(StartupError, match="'use_sim_time': refused"):
            cls(parameter_overrides=[Parameter('use_sim_time', value=True),
                                     Parameter('backend', value='internal')]
                if cls is PamDriver else [Parameter('use_sim_time', value=True)])
    r = make_rig(cls=DriverRig)
    plant = SimPlant()
    r.add(plant)
    for node in (r.driver, plant):
        res = node.set_parameters([Parameter('use_sim_time', value=True)])[0]
        assert not res.successful and 'refused' in res.reason
        assert node.get_parameter('use_sim_time').value is False
        assert not node.get_clock().ros_time_is_active


def test_use_sim_time_on_the_command_line_is_one_line_exit_2():
    cmd = [sys.executable, '-m', 'bip_ros.ros.nodes.sim_plant', '--ros-args', '-p',
           'use_sim_time:=true']
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=60, env=os.environ.copy())
    assert out.returncode == 2
    lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "'use_sim_time': refused" in lines[0]


def test_sim_plant_vents_to_rest_when_the_valve_commands_stop(make_rig):
    """The driver killed at max: sim_plant's own watchdog brings every muscle back within
    15 kPa of rest in <= 0.5 s of plant time after the last command it received."""
    m = MUSCLES
    plant = SimPlant()
    r = make_rig(plant)
    pub = r.node.create_publisher(JointState, '/pam/valve_command', COMMAND_QOS)
    t_last = [None]
    # valves at max (200 Hz), as a driver holding max does, for 1.5 s and until every muscle
    # is within 30 kPa of max: a CPU stall slows plant time (its step is capped at 50 ms)
    # and may drop a burst as a flood, so the fill is waited for, not timed
    start = time.monotonic()
    full = False
    while not full and time.monotonic() - start < 10.0:
        pub.publish(joint_state(m.names, m.max_pa, sec_to_stamp(now_sec(r.node))))
        r.ex.spin_once(timeout_sec=0.005)
        full = (time.monotonic() - start >= 1.5
                and np.all(plant.plant.true_pressure > m.max_pa - 30e3))
    r.spin(0.02)
    assert plant.commands_received > 50
    assert full, plant.plant.true_pressure
    vents_before = plant.watchdog.timeouts      # a stall in the fill may have vented once
    seen = [plant.commands_received]
    t_last[0] = plant.plant.time            # the driver dies here: no command after this
    samples = []

    def back():
        if plant.commands_received != seen[0]:  # one still in flight: it counts as the last
            seen[0], t_last[0] = plant.commands_received, plant.plant.time
        samples.append((plant.plant.time, plant.plant.true_pressure))
        return np.all(np.abs(samples[-1][1] - m.rest_pa) <= 15e3)

    assert r.spin(3.0, until=back)
    took = samples[-1][0] - t_last[0]
    print(f'\nsim_plant: valve commands stopped at max -> within 15 kPa of rest after '
          f'{took:.3f} s of plant time (command_timeout_s {plant.command_timeout_s:g})')
    assert took <= 0.5
    assert plant.watchdog.timeouts == vents_before + 1 and plant.watchdog.timed_out
    level, text, vals = plant._diag()
    assert level == Diagnostics.WARN and 'vented to rest' in text
    assert vals['watchdog_vents'] == vents_before + 1
