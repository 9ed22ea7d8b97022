"""pam_driver's device side: load and open the ValveIO of its backend, arm the device's own
command watchdog, wait for the first valid measurement, read the device each tick.

After a stall of the driver longer than ``device_timeout_s`` (the device watchdog vented the
plant) :class:`bip_ros.control.limits.StallReseed` re-seeds the command from the measured
pressures, so the muscles refill at the rate limit, not at the valve's rate.

A mixin of :class:`bip_ros.ros.nodes.pam_driver.PamDriver` (it reads the driver's ``p``,
``muscles``, ``backend``, ``valve_io`` and its input handling); kept apart so the node file
stays readable in one sitting.
"""
from __future__ import annotations

import importlib
import time

from sensor_msgs.msg import JointState

from bip_ros.control.limits import StallReseed
from bip_ros.control.validation import ValidationError, check_vector
from bip_ros.control.valve_io import ValveIO, ValveIOError
from bip_ros.params import ConfigError
from bip_ros.ros.inputs import joint_values
from bip_ros.ros.qos import SENSOR_QOS
from bip_ros.ros.runtime import StartupError, require
from bip_ros.sim.loopback_io import LoopbackValveIO
from bip_ros.sim.plant import PlantParams

__all__ = ['DriverDevice', 'load_valve_io']


def load_valve_io(spec: str, names) -> ValveIO:
    """Instantiate ``package.module:ClassName`` (a ValveIO subclass) with the muscle names."""
    if ':' not in spec:
        raise StartupError(f"parameter 'valve_io_class': expected 'package.module:Class', "
                           f'got {spec!r}')
    mod_name, cls_name = spec.split(':', 1)
    try:
        cls = getattr(importlib.import_module(mod_name), cls_name)
    except (ImportError, AttributeError) as exc:
        raise StartupError(f"parameter 'valve_io_class': cannot load {spec!r} ({exc})") from None
    if not (isinstance(cls, type) and issubclass(cls, ValveIO)):
        raise StartupError(f"parameter 'valve_io_class': {spec!r} is not a ValveIO subclass")
    try:
        return cls(names)
    except Exception as exc:  # noqa: BLE001 - any device failure at start-up is fatal
        raise StartupError(f'valve_io {spec!r} failed to open: {exc}') from None


class DriverDevice:
    """The ValveIO side of pam_driver (see the module doc)."""

    def _open_valve_io(self) -> ValveIO | None:
        m, p = self.muscles, self.p
        if self._given_valve_io is not None:
            return self._given_valve_io
        if self.backend == 'hardware':
            require(bool(p['valve_io_class']), "backend 'hardware' needs parameter "
                    "'valve_io_class' ('package.module:Class')")
            return load_valve_io(p['valve_io_class'], m.names)
        if self.backend == 'internal':
            try:
                return LoopbackValveIO(m.names, PlantParams.load(), p0=m.rest_pa,
                                       safe_pa=m.rest_pa, seed=int(p['internal_seed']))
            except (ConfigError, FileNotFoundError) as exc:
                raise StartupError(f'internal plant: {exc}') from None
        return None

    def _arm_device_watchdog(self) -> None:
        """Arm the ValveIO's own command timeout (the board vents when this driver dies)."""
        self.stall_reseed = StallReseed(gap_s=float(self.p['device_timeout_s']))
        if self.valve_io is None:
            self.device_watchdog = ('sim backend: sim_plant vents after its command_timeout_s')
            return
        timeout = float(self.p['device_timeout_s'])
        try:
            armed = bool(self.valve_io.set_command_timeout(timeout))
        except ValveIOError as exc:
            raise StartupError(f'valve_io set_command_timeout({timeout:g}) failed: {exc}') \
                from None
        name = type(self.valve_io).__name__
        if armed:
            self.device_watchdog = f'armed: {name} goes safe after {timeout:g} s without commands'
        else:
            self.device_watchdog = (f'not supported by {name}: if this driver dies the valves '
                                    'keep their last command')
            self.get_logger().warning(f'device watchdog {self.device_watchdog}')

    def _check_sensors(self) -> None:
        """Wait (at most ``configure_timeout_s``) for one valid pressure measurement."""
        timeout = float(self.p['configure_timeout_s'])
        deadline = time.monotonic() + timeout
        lo, hi = self.p['sensor_min_pa'], self.p['sensor_max_pa']
        why = 'nothing received'
        while True:
            left = deadline - time.monotonic()
            try:
                if self.valve_io is not None:
                    _, pa = self.valve_io.read_pressures()
                    check_vector(pa, self.muscles.n, 'valve_io pressures', lo=lo, hi=hi)
                    return
                from rclpy.wait_for_message import wait_for_message
                ok, msg = wait_for_message(JointState, self, 'pam/sensor',
                                           qos_profile=SENSOR_QOS, time_to_wait=max(left, 0.0))
                if ok:
                    joint_values(msg.name, msg.position, self.muscles, 'pam/sensor', lo=lo,
                                 hi=hi)
                    return
            except (ValveIOError, ValidationError) as exc:
                why = str(exc)
            if time.monotonic() >= deadline:
                source = 'the ValveIO' if self.valve_io is not None else \
                    self.resolve_topic_name('pam/sensor')
                raise StartupError(f'no valid pressure measurement from {source} within '
                                   f'{timeout:g} s ({why})')
            time.sleep(0.01)

    def _read_device(self, now: float) -> None:
        try:
            stamp, pa = self.valve_io.read_pressures()
        except ValveIOError as exc:
            self.drops.drop('valve_io', 'device', str(exc), now)
            return
        if stamp == self._meas_stamp:
            return
        self._meas_stamp = stamp
        try:
            vals = check_vector(pa, self.muscles.n, 'valve_io pressures',
                                lo=self.p['sensor_min_pa'], hi=self.p['sensor_max_pa'])
        except ValidationError as exc:
            self.drops.drop('valve_io', exc.reason, str(exc), now)
            return
        self._accept_measurement(now, vals)

    def _reseed_after_stall(self, now: float, dt: float, meas, new: bool) -> None:
        """Loop thread, under the lock, before the supervisor's target: after a tick gap the
        muscles measured far below the command restart from the measurement (rate limit)."""
        mask = self.stall_reseed.select(now, dt, self.limiter.output, meas,
                                        new and self.sensor_distrusted is None)
        if mask.any():
            self.supervisor.reseed(meas, mask, now)
            self.pid.reset_channels(mask, self.limiter.output)
