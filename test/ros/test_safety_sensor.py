"""The driver trusts its sensor only as far as its plant model (issue 10 item 3, sim backend):
a ``/pam/sensor`` spoofed at 0 Pa and a stuck valve latch the e-stop and vent, naming the
muscle(s); a second publisher on ``/pam/sensor`` latches the driver's e-stop and one on
``/pam/valve_command`` vents sim_plant, both naming both publishers.

The spoofer / stuck valve is a relay in the test node between sim_plant and the driver (the
only publisher on the relayed topic, so the one-commander rule does not see it): sim_plant's
``pam/sensor`` (and ``pam/valve_command``) are remapped to ``pam/sensor_raw``
(``pam/valve_raw``).

Also: /pam/state is withheld while the sensor is not trusted (no spoofed value goes out), and
after a stall of the driver's control thread the muscles refill at the rate limit (the
re-seed of docs/SAFETY.md)."""
from __future__ import annotations

import threading
import time

import numpy as np
import pytest
import rclpy

from driver_harness import ReferenceFeed, driver_overrides
from node_harness import NodeRig, spin
from rclpy.lifecycle import TransitionCallbackReturn
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from bip_ros.params import MuscleSet
from bip_ros.ros.convert import joint_state, now_sec, sec_to_stamp, stamp_to_sec
from bip_ros.ros.diagnostics import Diagnostics
from bip_ros.ros.nodes.pam_driver import PamDriver
from bip_ros.ros.nodes.sim_plant import SimPlant
from bip_ros.ros.qos import COMMAND_QOS, RELIABLE_QOS, SENSOR_QOS

SUCCESS = TransitionCallbackReturn.SUCCESS
M = MuscleSet.load()


@pytest.fixture(scope='module', autouse=True)
def ros(ros_context):
    yield


class SensorBench(ReferenceFeed, NodeRig):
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
        self.states: list[tuple] = []       # (receive time, /pam/state values)
        self.node.create_subscription(JointState, '/pam/state', lambda msg: self.states.append(
            (time.monotonic(), np.asarray(msg.position, float))), SENSOR_QOS)
        self.stall_s = 0.0                  # > 0: the driver's next tick stalls this long
        self.sensor_rows: list[tuple] = []  # (sim_plant's stamp, measured) as relayed
        self.driver = self.add(PamDriver(parameter_overrides=driver_overrides(
            autostart=False, backend='sim', operator_token_path=str(token_path))))
        self.rows: list[tuple] = []
        self.driver.tick_hook = self._hook
        done = []
        thread = threading.Thread(target=lambda: done.append(self.driver.trigger_configure()))
        thread.start()                      # configure waits for a /pam/sensor: keep spinning
        spin(self.ex, 15.0, until=lambda: not thread.is_alive())
        thread.join(1.0)
        assert done == [SUCCESS], self.driver.transition_error
        assert self.driver.trigger_activate() == SUCCESS

    def _hook(self, now, target, cmd, state):
        self.rows.append((now, self.plant.plant.true_pressure, self.driver._meas, state))
        if self.stall_s > 0.0:              # the control thread stalls (GC pause, steal)
            stall, self.stall_s = self.stall_s, 0.0
            time.sleep(stall)

    def _relay_sensor(self, msg):
        self.sensor_rows.append((stamp_to_sec(msg.header.stamp), np.asarray(msg.position, float)))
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
        return self.publish_refs(values, seconds, until=until, step=0.002)

    def follow(self, values, timeout=20.0):
        return super().follow(values, timeout, step=0.002)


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
    n0, s0 = len(bench.rows), len(bench.states)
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
    # /pam/state is honest: published before, no spoofed value ever, nothing while distrusted
    assert s0 > 0
    after = bench.states[s0:]
    spoofed = [v for _, v in after if np.any(v < 50e3)]
    t_trip = t0 + trip
    late = [t for t, _ in after if t > t_trip + 0.2]
    print(f'/pam/state after the spoof: {len(after)} messages ({len(spoofed)} spoofed, '
          f'{len(late)} later than 0.2 s after the trip); withheld {vals["state_withheld"]}')
    # a loop tick longer than device_timeout_s (CPU steal) widens the plant model's envelope
    # to the rest pressure (docs/SAFETY.md, driver stalls): a spoof at 0 Pa is then inside it
    # for a while, undetectable, and goes out until the check trips. Without such a gap: none.
    ticks = np.array([r[0] for r in rows])
    widened = ticks[(np.diff(ticks, prepend=ticks[0]) > d.p['device_timeout_s'])
                    & (ticks <= t_trip)]
    print(f'loop gaps > device_timeout_s before the trip: {widened.size}')
    if widened.size == 0:
        assert not spoofed                      # before: every message after the spoof
    assert not late and vals['state_withheld'] > 0 and '/pam/state withheld' in text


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


def _rise_ratio(rows, window_s: float = 0.05) -> float:
    """Largest rise of the measured pressure over ``window_s`` of sim_plant's stamps, as a
    multiple of each muscle's rate limit."""
    t = np.array([r[0] for r in rows])
    meas = np.array([r[1] for r in rows])
    j = np.searchsorted(t, t + window_s)
    k = j < t.size
    slope = (meas[j[k]] - meas[k]) / (t[j[k]] - t[k])[:, None]
    return float(np.max(slope / M.max_rate_pa_s))


def test_after_a_stall_of_the_control_thread_the_muscles_refill_at_the_rate_limit(bench):
    """A 0.6 s stall of the driver's loop thread (the executor, sim_plant, keeps running, so
    sim_plant's command_timeout_s vents the plant): afterwards the measured pressure, against
    sim_plant's own stamps, rises at most 2.5 x the rate limit over any 50 ms. Justification:
    an ordinary rate-limited step rises up to 1.45 x (the PID leads the ramp;
    test/unit/test_safety_stall.py); the 800 Pa sensor noise adds at most 6 sigma * sqrt(2) /
    50 ms = 0.14 x; sim_plant stamps a sample after its step, a few ms late when its thread
    waits for the GIL on a loaded machine (10 ms on 50 ms: x 1.2), so 1.45 * 1.2 + 0.14 = 1.9
    with room left. Before the re-seed: 4 x (the plant's 4 MPa/s fill limit; measured 3.9 to
    4.6 x here with the re-seed disabled)."""
    d = bench.driver
    target = M.rest_pa + 0.5 * (M.max_pa - M.rest_pa)
    assert bench.follow(M.rest_pa) and _settled(bench, M.rest_pa)
    s_step = len(bench.sensor_rows)
    assert bench.follow(target) and _settled(bench, target)      # an ordinary step
    step_ratio = _rise_ratio(bench.sensor_rows[s_step:])
    n0, s0 = len(bench.rows), len(bench.sensor_rows)
    bench.stall_s = 0.6
    bench.publish(target, 0.3, until=lambda: bench.stall_s == 0.0)
    ok = bench.publish(target, 6.0, until=lambda: len(bench.rows) > n0 + 3 and np.all(
        np.abs(bench.plant.plant.true_pressure - target) < 15e3))
    bench.publish(target, 0.3)
    stalled = float(np.diff([r[0] for r in bench.rows[n0:]]).max())
    rows = bench.sensor_rows[s0:]
    vented = float(np.max(target - np.min([r[1] for r in rows], axis=0)))
    ratio = _rise_ratio(rows)
    print(f'\ncontrol thread stalled {stalled:.2f} s (plant vented by {vented / 1e3:.0f} kPa): '
          f'worst rise {ratio:.2f} x the rate limit over 50 ms (an ordinary step rest -> '
          f'target here: {step_ratio:.2f} x); back within 15 kPa: {ok}; '
          f're-seeds {d.stall_reseed.reseeded}')
    assert vented > 50e3, 'the stall did not vent: nothing tested'
    assert ok and ratio <= 2.5
    assert d.sensor_distrusted is None and not d.supervisor.estop_latched
