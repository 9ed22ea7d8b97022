"""sim_plant: the simulated valves and muscles (PamPlant) at 500 Hz on their own deadline thread.

Subscribes ``/pam/valve_command`` (JointState, Pa), steps :class:`bip_ros.sim.plant.PamPlant`
with the measured time step on the latest valid command and publishes the noisy measurement
on ``/pam/sensor`` every tick.

Stale valve commands: a real proportional valve holds its last set point when its master
stops talking, so the simulated valves **hold the last valid command** (initially the
initial pressure); staleness (no valid command for ``command_timeout_s``) is only reported in
``/diagnostics`` (the driver's own watchdogs handle safety). Invalid commands (names, lengths,
NaN/inf, out of [0, supply]) are dropped and counted.

Plant dynamics come from ``config/plant.yaml`` (section ``sim_plant``) as defaults of the
parameters below, so ``--params-file config/plant.yaml`` and ``-p dead_time_s:=0.02`` both
work; ``config/sim_plant.yaml`` holds the node's own settings.
"""
from __future__ import annotations

import threading
import time

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState

from bip_ros.params import ConfigError
from bip_ros.control.loop import DeadlineLoop
from bip_ros.control.validation import StampChecker
from bip_ros.ros.convert import joint_state, now_sec, stamp_to_sec
from bip_ros.ros.declare import declare, declare_muscles, positive, reject_changes
from bip_ros.ros.diagnostics import Diagnostics
from bip_ros.ros.inputs import DropLog, InputSet, joint_values
from bip_ros.ros.qos import SENSOR_QOS
from bip_ros.ros.runtime import StartupError, require, run
from bip_ros.sim.plant import PamPlant, PlantParams

INITIAL = ('rest', 'zero', 'min')


class SimPlant(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('sim_plant', **kwargs)
        self.muscles = m = declare_muscles(self)
        try:
            d = PlantParams.load()
        except (ConfigError, FileNotFoundError) as exc:
            raise StartupError(f'plant parameters: {exc}') from None
        kw = {
            'rate_hz': declare(self, 'rate_hz', float(d.rate_hz), 'plant step rate, Hz',
                               read_only=True, lo=10.0, hi=5000.0),
            'dead_time_s': declare(self, 'dead_time_s', float(d.dead_time_s),
                                   'valve + tubing dead time, s', read_only=True, lo=0.0, hi=1.0),
            'tau_pressure_pa': tuple(declare(self, 'tau_pressure_pa', list(map(float,
                                     d.tau_pressure_pa)), 'lag breakpoints, Pa', read_only=True)),
            'tau_s': tuple(declare(self, 'tau_s', list(map(float, d.tau_s)),
                                   'lag time constants at the breakpoints, s', read_only=True)),
            'max_fill_rate_pa_per_s': declare(self, 'max_fill_rate_pa_per_s',
                                              float(d.max_fill_rate_pa_per_s),
                                              'choked inflow limit, Pa/s', read_only=True),
            'max_exhaust_rate_pa_per_s': declare(self, 'max_exhaust_rate_pa_per_s',
                                                 float(d.max_exhaust_rate_pa_per_s),
                                                 'choked outflow limit, Pa/s', read_only=True),
            'hysteresis_pa': declare(self, 'hysteresis_pa', float(d.hysteresis_pa),
                                     'play half-width, Pa', read_only=True),
            'sensor_noise_std_pa': declare(self, 'sensor_noise_std_pa',
                                           float(d.sensor_noise_std_pa),
                                           'sensor noise std, Pa', read_only=True),
            'supply_pressure_pa': declare(self, 'supply_pressure_pa',
                                          float(d.supply_pressure_pa),
                                          'supply pressure (true pressure ceiling), Pa',
                                          read_only=True),
            'seed': declare(self, 'seed', int(d.seed), 'noise seed', read_only=True),
        }
        try:
            self.params_ = PlantParams(**kw)
        except (ConfigError, TypeError) as exc:
            raise StartupError(f'sim_plant: {exc}') from None
        initial = declare(self, 'initial_pressure', 'rest',
                          'initial muscle pressure: rest | zero | min', read_only=True)
        require(initial in INITIAL, f"parameter 'initial_pressure': must be one of "
                f'{", ".join(INITIAL)}, got {initial!r}')
        self.command_timeout_s = declare(self, 'command_timeout_s', 0.05,
                                         'valve commands reported stale after, s (valves hold)',
                                         lo=0.001, hi=60.0)
        max_rate = declare(self, 'command_max_rate_hz', 1500.0,
                           'flood guard on /pam/valve_command, Hz', read_only=True, lo=1.0,
                           hi=1e5)
        max_future = declare(self, 'max_future_s', 0.05, 'accept stamps this far ahead, s',
                             read_only=True, lo=0.0, hi=10.0)
        max_age = declare(self, 'max_age_s', 0.1, 'drop commands older than, s',
                          read_only=True, lo=0.001, hi=100.0)
        period = declare(self, 'diagnostics_period_s', 1.0, '/diagnostics period, s',
                         read_only=True, lo=0.05, hi=60.0)
        reject_changes(self, {'command_timeout_s': positive})
        if hasattr(self, 'add_post_set_parameters_callback'):
            self.add_post_set_parameters_callback(self._apply_params)
        p0 = {'rest': m.rest_pa, 'zero': np.zeros(m.n), 'min': m.min_pa}[initial]
        self.plant = PamPlant(self.params_, n=m.n, p0=p0)
        self._cmd = np.asarray(p0, dtype=float).copy()
        self._cmd_t: float | None = None
        self._lock = threading.Lock()
        self.drops = DropLog(self)
        self.inputs = InputSet(self, self.drops)
        self._stamps = StampChecker(max_future, max_age)
        self.stale_ticks = 0
        self.pub = self.create_publisher(JointState, '/pam/sensor', SENSOR_QOS)
        self.command_input = self.inputs.subscribe(
            JointState, '/pam/valve_command', SENSOR_QOS, validate=self._check_command,
            deliver=self._take_command, max_rate_hz=max_rate, burst=50,
            flood_text='above command_max_rate_hz')
        self.diagnostics = Diagnostics(self, period)
        self.diagnostics.add('plant', self._diag)
        self.diagnostics.add_inputs(self.inputs)
        self._closed = False
        self.loop = DeadlineLoop(1.0 / kw['rate_hz'], self._tick, name='sim_plant-500Hz',
                                 on_error=lambda e: self.drops.drop(
                                     'loop', 'exception', repr(e), time.monotonic()))
        self.loop.start()

    def _apply_params(self, params) -> None:
        for prm in params:
            if prm.name == 'command_timeout_s':
                self.command_timeout_s = float(prm.value)

    @property
    def commands_received(self) -> int:
        """Valid valve commands taken so far."""
        return self.command_input.accepted

    def _check_command(self, msg: JointState) -> np.ndarray:
        vals = joint_values(msg.name, msg.position, self.muscles, '/pam/valve_command', lo=0.0,
                            hi=self.params_.supply_pressure_pa)
        self._stamps.check(stamp_to_sec(msg.header.stamp), now_sec(self))
        return vals

    def _take_command(self, vals: np.ndarray) -> None:
        with self._lock:
            self._cmd = vals
            self._cmd_t = time.monotonic()

    def _tick(self, now: float, dt: float) -> None:
        with self._lock:
            cmd = self._cmd
            if self._cmd_t is None or now - self._cmd_t > self.command_timeout_s:
                self.stale_ticks += 1
        meas = self.plant.step(cmd, min(dt, 0.05))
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
            age = float('inf') if self._cmd_t is None else now - self._cmd_t
        stale = age > self.command_timeout_s
        vals = {**s, 'command_age_s': age, 'stale_ticks': self.stale_ticks}
        level = Diagnostics.WARN if stale or s['errors'] else Diagnostics.OK
        return level, ('valve commands stale (valves hold)' if stale else
                       f'{s["rate_hz"]:.1f} Hz'), vals

    def close(self) -> None:
        self._closed = True
        self.loop.stop()


def main(args=None) -> int:
    return run(SimPlant, args)


if __name__ == '__main__':
    raise SystemExit(main())
