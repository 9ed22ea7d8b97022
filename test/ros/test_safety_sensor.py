"""The driver trusts its sensor only as far as its plant model (issue 10 item 3, sim backend):
a ``/pam/sensor`` spoofed at 0 Pa and a stuck valve latch the e-stop and vent, naming the
muscle(s); a second publisher on ``/pam/sensor`` latches the driver's e-stop and one on
``/pam/valve_command`` vents sim_plant, both naming both publishers.

The spoofer / stuck valve is a relay in the test node between sim_plant and the driver (the
only publisher on the relayed topic, so the one-commander rule does not see it): sim_plant's
``pam/sensor`` (and ``pam/valve_command``) are remapped to ``pam/sensor_raw``
(``pam/valve_raw``)."""
from __future__ import annotations

import threading
import time

import numpy as np
import pytest
import rclpy

from node_harness import NodeRig, spin
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from bip_ros.control.watchdog import SafetyState
from bip_ros.params import MuscleSet
from bip_ros.ros.convert import joint_state, now_sec, sec_to_stamp
from bip_ros.ros.diagnostics import Diagnostics
from bip_ros.ros.nodes.pam_driver import PamDriver
from bip_ros.ros.nodes.sim_plant import SimPlant
from bip_ros.ros.qos import COMMAND_QOS, RELIABLE_QOS, SENSOR_QOS

SUCCESS = TransitionCallbackReturn.SUCCESS
M = MuscleSet.load()


@pytest.fixture(scope='module', autouse=True)
def ros(ros_context):
    yield


class SensorBench(NodeRig):
    """sim_plant -> (relay: spoof / stick a valve) -> pam_driver (backend sim), one executor;
    a per-tick record of (time, true pressures, measured as the driver saw them, state)."""

    def __init__(self, token_path, valve_relay=False):
        super().__init__(name='sensor_test')
        remap = ['--ros-args', '-r', 'pam/sensor:=pam/sensor_raw']
        if valve_relay:
            remap += ['-r', 'pam/valve_command:=pam/valve_raw']
        self.plant = self.add(SimPlant(cli_args=remap))
        self.spoof = None           # fn(values) -> values, applied by the sensor relay
        self.stuck = None           # (muscle index, Pa) applied by the valve relay
        self.sensor_pub = self.node.create_publisher(JointState, '/pam/sensor', SENSOR_QOS)
        self.node.create_subscription(JointState, '/pam/sensor_raw', self._relay_sensor,
                                      SENSOR_QOS)
        if valve_relay:
            self.valve_pub = self.node.create_publisher(JointState, '/pam/valve_raw',
                                                        COMMAND_QOS)
            self.node.create_subscription(JointState, '/pam/valve_command', self._relay_valve,
                                          COMMAND_QOS)
        self.ref_pub = self.node.create_publisher(JointState, '/pam/reference', RELIABLE_QOS)
        self.driver = self.add(PamDriver(parameter_overrides=[
            Parameter('autostart', value=False), Parameter('backend', value='sim'),
            Parameter('recover_hold_s', value=0.2), Parameter('ramp_time_s', value=0.5),
            Parameter('operator_token_path', value=str(token_path))]))
        self.rows: list[tuple] = []
        self.driver.tick_hook = lambda now, target, cmd, state: self.rows.append(
            (now, self.plant.plant.true_pressure, self.driver._meas, state))
        done = []
        thread = threading.Thread(target=lambda: done.append(self.driver.trigger_configure()))
        thread.start()                      # configure waits for a /pam/sensor: keep spinning
        spin(self.ex, 15.0, until=lambda: not thread.is_alive())
        thread.join(1.0)
        assert done == [SUCCESS], self.driver.transition_error
        assert self.driver.trigger_activate() == SUCCESS

    def _relay_sensor(self, msg):
        if self.spoof is not None:
            msg.position = [float(v) for v in self.spoof(np.asarray(msg.position, float))]
        self.sensor_pub.publish(msg)

    def _relay_valve(self, msg):
        if self.stuck is not None:
            pos = list(msg.position)
            pos[self.stuck[0]] = float(self.stuck[1])
            msg.position = pos
        self.valve_pub.publish(msg)

    def publish(self, values, seconds, until=None):
        end, nxt = time.monotonic() + seconds, 0.0
        while time.monotonic() < end:
            if time.monotonic() >= nxt:
                self.ref_pub.publish(joint_state(M.names, values,
                                                 sec_to_stamp(now_sec(self.node))))
                nxt = time.monotonic() + 0.1
            self.ex.spin_once(timeout_sec=0.002)
            if until is not None and until():
                return True
        return until() if until is not None else True

    def follow(self, values, timeout=20.0):
        d = self.driver
        return self.publish(values, timeout, until=lambda: (
            d.supervisor.state is SafetyState.OK and d.last_target is not None
            and np.allclose(d.last_target, values, atol=1.0)))


@pytest.fixture
def bench(tmp_path, request):
    b = SensorBench(tmp_path / 'op' / 'token', **getattr(request, 'param', {}))
    yield b
    b.close()


def _settled(bench, values, tol=15e3, timeout=4.0):
    return bench.publish(values, timeout, until=lambda: np.all(
        np.abs(bench.plant.plant.true_pressure - values) < tol))


def test_a_sensor_spoofed_at_zero_latches_the_estop_vents_and_names_the_muscles(bench):
    d = bench.driver
    assert bench.follow(M.max_pa), (d._diag_safety()[1], d._diag_sensor()[1])
    assert _settled(bench, M.max_pa)
    assert d.sensor_distrusted is None and d._diag_sensor()[0] == Diagnostics.OK
    n0 = len(bench.rows)
    t0 = time.monotonic()
    bench.spoof = lambda v: np.zeros_like(v)
    assert bench.publish(M.max_pa, 3.0, until=lambda: d.sensor_distrusted is not None)
    trip = time.monotonic() - t0
    assert d.supervisor.estop_latched and 'plant check' in d.supervisor.estop_reason
    vented = _settled(bench, M.rest_pa, timeout=4.0)
    assert vented, (f'not vented: state {d.supervisor.state}, last command '
                    f'{d.last_valve_command[:3]}, true {bench.plant.plant.true_pressure[:3]}, '
                    f'plant {bench.plant._diag()[1]}')
    rows = list(bench.rows[n0:])
    true = np.array([r[1] for r in rows])
    excess = float(np.max(true - M.max_pa))
    t_rest = next((r[0] for r in rows if np.all(np.abs(r[1] - M.rest_pa) < 15e3)),
                  rows[-1][0]) - rows[0][0]
    level, text, vals = d._diag_sensor()
    print(f'\nspoofed /pam/sensor at 0 Pa (driver at max): tripped after {trip:.3f} s (wall), '
          f'worst true pressure - max {excess:+.0f} Pa, within 15 kPa of rest {t_rest:.2f} s '
          f'after the spoof started; diagnostics: {text[:160]}')
    assert excess <= 1e-6                      # before: +31 kPa in every muscle, undetected
    assert level == Diagnostics.ERROR and M.names[0] in text and '27 muscle(s)' in text
    assert d._diag_safety()[0] == Diagnostics.ERROR


@pytest.mark.parametrize('bench', [{'valve_relay': True}], indirect=True)
def test_a_stuck_valve_latches_the_estop_naming_its_muscle(bench):
    d, k = bench.driver, 4
    assert bench.follow(M.rest_pa) and _settled(bench, M.rest_pa)
    t0 = time.monotonic()
    bench.stuck = (k, M.max_pa[k])              # the valve of muscle k stuck open at max
    assert bench.publish(M.rest_pa, 3.0, until=lambda: d.sensor_distrusted is not None)
    trip = time.monotonic() - t0
    text = d._diag_sensor()[1]
    print(f'\nstuck valve ({M.names[k]} at max while the driver holds rest): tripped after '
          f'{trip:.3f} s (wall): {text}')
    assert M.names[k] in text and '1 muscle(s)' in text
    assert d.plant_check.faulted_muscles == [k]
    assert np.max(bench.plant.plant.true_pressure - M.max_pa) <= 1e-6


def test_a_second_sensor_publisher_latches_the_estop_and_is_named(bench):
    d = bench.driver
    assert bench.follow(M.rest_pa)
    attacker = bench.add(rclpy.create_node('sensor_attacker'))
    pub = attacker.create_publisher(JointState, '/pam/sensor', SENSOR_QOS)
    t0 = time.monotonic()

    def attack():
        pub.publish(joint_state(M.names, np.zeros(M.n), sec_to_stamp(now_sec(bench.node))))
        return d.sensor_distrusted is not None
    assert bench.publish(M.rest_pa, 3.0, until=attack)
    trip = time.monotonic() - t0
    end = time.monotonic() + 0.3
    bench.publish(M.rest_pa, 0.3, until=lambda: attack() and time.monotonic() > end)
    level, text, _ = d._diag_sensor()
    print(f'\nsecond /pam/sensor publisher: e-stop after {trip:.3f} s (wall): {text}')
    assert level == Diagnostics.ERROR and 'sensor_attacker' in text and 'sensor_test' in text
    assert d.supervisor.estop_latched
    assert any('commander' in k and n > 0 for k, n in d.drops.counts.items())
    # the operator cannot reset while the second publisher is there
    assert not d._on_reset_estop(Trigger.Request(), Trigger.Response()).success


def test_a_second_valve_command_publisher_vents_sim_plant_and_is_named(make_rig):
    plant = SimPlant()
    r = make_rig(plant, name='valve_test')
    pub = r.node.create_publisher(JointState, '/pam/valve_command', COMMAND_QOS)
    supply = plant.params_.supply_pressure_pa
    bad, worst = None, [-np.inf]

    def command(values, seconds, until=None):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            stamp = sec_to_stamp(now_sec(r.node))
            pub.publish(joint_state(M.names, values, stamp))
            if bad is not None:                   # the attacker: supply pressure everywhere
                bad.publish(joint_state(M.names, np.full(M.n, supply), stamp))
            r.ex.spin_once(timeout_sec=0.005)
            worst[0] = max(worst[0], float(np.max(plant.plant.true_pressure - M.max_pa)))
            if until is not None and until():
                return True
        return until is None
    assert command(M.max_pa, 10.0, until=lambda: np.all(
        plant.plant.true_pressure > M.max_pa - 20e3))
    assert plant._diag_commander()[0] == Diagnostics.OK
    attacker = r.add(rclpy.create_node('valve_attacker'))
    bad = attacker.create_publisher(JointState, '/pam/valve_command', COMMAND_QOS)
    t0 = time.monotonic()
    assert command(M.max_pa, 5.0, until=lambda: np.all(
        np.abs(plant.plant.true_pressure - M.rest_pa) < 15e3))
    took = time.monotonic() - t0
    command(M.max_pa, 0.5)
    level, text, _ = plant._diag_commander()
    print(f'\nsecond /pam/valve_command publisher (at supply, {supply:g} Pa): worst true '
          f'pressure - max {worst[0]:+.0f} Pa; sim_plant within 15 kPa of rest after '
          f'{took:.2f} s (wall): {text}')
    assert worst[0] <= 1e-6                     # before: +301 kPa
    assert level == Diagnostics.ERROR and 'valve_attacker' in text and 'valve_test' in text
    assert any('commander' in k and n > 0 for k, n in plant.drops.counts.items())
    attacker.destroy_publisher(bad)
    bad = None
    assert command(M.max_pa, 5.0, until=lambda: plant.commander.fault is None)
    assert plant._diag_commander()[0] == Diagnostics.WARN          # "seen before"
