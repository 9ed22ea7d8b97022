"""sim_plant: the simulated valves and muscles (PamPlant) at 500 Hz on their own deadline thread.

Subscribes ``/pam/valve_command`` (JointState, Pa), steps :class:`bip_ros.sim.plant.PamPlant`
with the measured time step on the latest valid command and publishes the noisy measurement
on ``/pam/sensor`` every tick.

Stale valve commands: the simulated valve terminal has a device-side watchdog
(:class:`bip_ros.control.valve_io.CommandTimeout`), as fieldbus valve terminals do: once the
first valid command arrived, no valid command for ``command_timeout_s`` (the driver died,
froze or lost the network) makes the valves **vent to the rest pressure** by themselves; it is
logged and reported in ``/diagnostics`` (WARN) and the next valid command takes over again.
Before the first command the valves hold the initial pressure. Invalid commands (names,
lengths, NaN/inf, out of [0, supply]) are dropped, counted, and do not feed the watchdog.
``use_sim_time`` is refused (the plant steps on the monotonic clock).

One commander: a second publisher on ``/pam/valve_command``
(:class:`bip_ros.ros.commander.SingleCommander`, checked every 0.1 s and, by the publisher
count, on every command) **vents the valves to rest** while it lasts, drops every command
meanwhile and is reported as ERROR in ``/diagnostics`` naming both publishers (WARN "seen
before" afterwards). The driver's plant check then latches the driver's e-stop if it was not
at rest.

The plant dynamics are parameters of this node too (``bip_ros.params.nodes.sim_plant``;
shipped in ``config/plant.yaml``, with their sources), so ``-p dead_time_s:=0.02`` works;
``config/sim_plant.yaml`` holds the node's own settings.
"""
from __future__ import annotations

import threading
import time

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState

from bip_ros.params import ConfigError
from bip_ros.params.nodes.sim_plant import SPEC
from bip_ros.control.loop import DeadlineLoop
from bip_ros.control.validation import StampChecker, ValidationError
from bip_ros.control.valve_io import CommandTimeout
from bip_ros.ros.clock_guard import refuse_time_source
from bip_ros.ros.commander import SingleCommander
from bip_ros.ros.convert import joint_state, now_sec, stamp_to_sec
from bip_ros.ros.declare import declare_params, muscle_set
from bip_ros.ros.diagnostics import Diagnostics
from bip_ros.ros.inputs import DropLog, InputSet, joint_values
from bip_ros.ros.qos import COMMAND_QOS, STREAM_QOS
from bip_ros.ros.runtime import StartupError, run
from bip_ros.sim.plant import PamPlant, PlantParams


class SimPlant(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('sim_plant', **kwargs)
        self.p = p = declare_params(self, SPEC, self._apply_params)
        refuse_time_source(self)
        self.muscles = m = muscle_set(p)
        try:
            self.params_ = PlantParams.from_params(p)
        except ConfigError as exc:
            raise StartupError(f'sim_plant: {exc}') from None
        initial = p['initial_pressure']
        self.command_timeout_s = p['command_timeout_s']
        max_rate, max_future, max_age = (p['command_max_rate_hz'], p['max_future_s'],
                                         p['max_age_s'])
        period = p['diagnostics_period_s']
        p0 = {'rest': m.rest_pa, 'zero': np.zeros(m.n), 'min': m.min_pa}[initial]
        self.plant = PamPlant(self.params_, n=m.n, p0=p0)
        self.watchdog = CommandTimeout(m.rest_pa, p0, self.command_timeout_s)
        self._vents_logged = 0
        self._lock = threading.Lock()
        self.drops = DropLog(self)
        self.inputs = InputSet(self, self.drops)
        self._stamps = StampChecker(max_future, max_age)
        self.stale_ticks = 0
        self.pub = self.create_publisher(JointState, 'pam/sensor', STREAM_QOS)
        self.command_input = self.inputs.subscribe(
            JointState, 'pam/valve_command', COMMAND_QOS, validate=self._check_command,
            deliver=self._take_command, max_rate_hz=max_rate, burst=50,
            flood_text='above command_max_rate_hz')
        self.commander = SingleCommander(self, self.command_input.subscription.topic_name)
        self._commander_t = 0.0
        self.create_timer(0.1, self._check_commander)
        self.diagnostics = Diagnostics(self, period)
        self.diagnostics.add('plant', self._diag)
        self.diagnostics.add('commander', self._diag_commander)
        self.diagnostics.add_inputs(self.inputs)
        self._closed = False
        self.loop = DeadlineLoop(1.0 / p['rate_hz'], self._tick, name='sim_plant-500Hz',
                                 on_error=lambda e: self.drops.drop(
                                     'loop', 'exception', repr(e), time.monotonic()))
        self.loop.start()

    def _apply_params(self, changed: dict) -> None:
        """command_timeout_s: used from the next tick."""
        if 'command_timeout_s' in changed:
            self.command_timeout_s = changed['command_timeout_s']
            with self._lock:
                self.watchdog.set_timeout(self.command_timeout_s)

    @property
    def commands_received(self) -> int:
        """Valid valve commands taken so far."""
        return self.command_input.accepted

    def _check_commander(self) -> str | None:
        """More than one publisher on pam/valve_command: vent while it lasts (the fault)."""
        was = self.commander.fault
        self._commander_t = time.monotonic()
        fault = self.commander.check()
        if fault and not was:
            self.get_logger().error(f'valves vented to rest: {fault}')
        return fault

    def _diag_commander(self):
        c = self.commander
        if c.fault:
            return Diagnostics.ERROR, f'vented: {c.fault}', c.status()
        if c.faults_seen:
            return Diagnostics.WARN, f'one publisher now; seen before: {c.first_fault}', \
                c.status()
        return Diagnostics.OK, f'{len(c.publishers)} publisher(s) on {c.topic}', c.status()

    def _check_command(self, msg: JointState) -> np.ndarray:
        fault = self.commander.fault        # count_publishers: ~6 us, on every command
        if (self.count_publishers(self.commander.topic) > 1 if fault is None
                else time.monotonic() - self._commander_t >= 0.02):
            fault = self._check_commander()
        if fault:
            raise ValidationError('commander', fault)
        vals = joint_values(msg.name, msg.position, self.muscles, 'pam/valve_command', lo=0.0,
                            hi=self.params_.supply_pressure_pa)
        self._stamps.check(stamp_to_sec(msg.header.stamp), now_sec(self))
        return vals

    def _take_command(self, vals: np.ndarray) -> None:
        with self._lock:
            self.watchdog.feed(time.monotonic(), vals)

    def _tick(self, now: float, dt: float) -> None:
        with self._lock:
            cmd = self.muscles.rest_pa if self.commander.fault else self.watchdog.command(now)
            if self.watchdog.age(now) > self.command_timeout_s:
                self.stale_ticks += 1
            vents = self.watchdog.timeouts
        meas = self.plant.step(cmd, min(dt, 0.05))
        if vents != self._vents_logged:
            self._vents_logged = vents
            self.get_logger().warning(
                f'no valid valve command for {self.command_timeout_s:g} s: valves vented to '
                f'rest (device watchdog, {vents}x)')
        if self._closed:
            return
        try:
            self.pub.publish(joint_state(self.muscles.names, meas,
                                                self.get_clock().now().to_msg()))
        except Exception as exc:  # noqa: BLE001 - context shut down under us
            self.drops.drop('publish', 'error', str(exc), now)

    def _diag(self):
        s = self.loop.stats.summary()
        now = time.monotonic()
        with self._lock:
            age = self.watchdog.age(now)
            vented, vents = self.watchdog.timed_out, self.watchdog.timeouts
        stale = age > self.command_timeout_s
        vals = {**s, 'command_age_s': age, 'stale_ticks': self.stale_ticks,
                'watchdog_vents': vents, 'command_timeout_s': self.command_timeout_s}
        level = Diagnostics.WARN if stale or s['errors'] else Diagnostics.OK
        if vented:
            text = f'valve commands stale for {age:.1f} s: vented to rest (device watchdog)'
        elif stale:
            text = 'no valve command yet (valves hold the initial pressure)'
        else:
            text = f'{s["rate_hz"]:.1f} Hz'
        return level, text, vals

    def close(self) -> None:
        self._closed = True
        self.loop.stop()


def main(args=None) -> int:
    return run(SimPlant, args)


if __name__ == '__main__':
    raise SystemExit(main())
