"""pam_driver's trust in its pressure sensor: the plant-model check and one publisher on
``pam/sensor``.

- :class:`bip_ros.control.plant_check.PlantCheck` runs the driver's own model of the plant (the
  ``sim_plant`` parameters of ``plant_check_file``, default ``config/plant.yaml``) on the valve
  commands it sends; measured pressures outside the model's envelope (spoofed, frozen or
  replayed sensor, stuck valve, leak) trip it. On by default for the ``sim`` and ``internal``
  backends (``plant_check: auto``), an option (``on``) for real valves.
- :class:`bip_ros.ros.commander.SingleCommander` on ``pam/sensor`` (backend ``sim``): a second
  publisher there is a fault naming both.

``/pam/state`` is honest: a measurement is published only while the sensor is trusted and the
plant check found it inside the model's envelope (+ margin) in every muscle
(:meth:`DriverPlant._state_honest`); anything else is withheld and counted
(``state_withheld`` in ``/diagnostics``), so a recorder never records a spoofed value as real.

Either fault **distrusts the sensor**: the e-stop latches with venting (no ramp: the command
falls to the rest pressure at the rate limit) and the loop goes feed-forward (a closed loop on
a spoofed measurement would push the valves the wrong way). An operator's e-stop reset (refused
while a second publisher is there) trusts the sensor again and re-seeds the model.

A mixin of :class:`bip_ros.ros.nodes.pam_driver.PamDriver` (it reads ``p``, ``muscles``,
``backend``, ``supervisor``, ``_lock``, ``_meas``).
"""
from __future__ import annotations

import time

import numpy as np

from bip_ros.control.plant_check import PlantCheck
from bip_ros.control.validation import ValidationError
from bip_ros.params import ConfigError
from bip_ros.params.plant import PlantParams
from bip_ros.ros.commander import SingleCommander
from bip_ros.ros.diagnostics import Diagnostics
from bip_ros.ros.runtime import StartupError

__all__ = ['DriverPlant']

#: while faulted, a /pam/sensor message re-checks the publishers at most this often (s)
SENSOR_COMMANDER_MIN_PERIOD_S = 0.02


class DriverPlant:
    """The sensor-trust side of pam_driver (see the module doc)."""

    plant_check: PlantCheck | None = None
    sensor_commander: SingleCommander | None = None
    sensor_distrusted: str | None = None
    plant_check_text = 'not configured'
    _sensor_checked_t = 0.0
    state_withheld = 0              # /pam/state messages not published (sensor not trusted)

    def _configure_sensor_trust(self) -> None:
        """Build the plant check (per ``plant_check``) and the sensor's commander check."""
        p, m = self.p, self.muscles
        self.sensor_distrusted = None
        self.plant_check = None
        self.state_withheld = 0
        self._sensor_checked_t = 0.0
        mode = p['plant_check']
        if mode == 'on' or (mode == 'auto' and self.backend in ('sim', 'internal')):
            path = p['plant_check_file'] or None
            try:
                model = PlantParams.load(path)
                self.plant_check = PlantCheck(
                    model, m.n, 1.0 / p['rate_hz'], m.rest_pa,
                    margin_pa=p['plant_check_margin_pa'],
                    samples=int(p['plant_check_samples']),
                    latency_s=p['plant_check_latency_s'],
                    frozen_samples=int(p['plant_check_frozen_samples']),
                    gap_s=p['device_timeout_s'], names=m.names)
            except (ConfigError, FileNotFoundError, ValueError) as exc:
                raise StartupError(f'plant check: {exc}') from None
            self.plant_check_text = (f'on: model of {path or "config/plant.yaml"}, margin '
                                     f'{p["plant_check_margin_pa"]:g} Pa x '
                                     f'{int(p["plant_check_samples"])} samples')
        else:
            self.plant_check_text = f'off (plant_check {mode}, backend {self.backend})'
        self.sensor_commander = None
        if self.backend == 'sim':
            self.sensor_commander = SingleCommander(self, self.resolve_topic_name('pam/sensor'))
            self._ros['sensor_commander_timer'] = self.create_timer(
                0.1, self._check_sensor_commander)

    def _check_sensor_commander(self) -> str | None:
        """More than one publisher on pam/sensor: distrust the sensor; the fault or None."""
        c = self.sensor_commander
        if c is None:
            return None
        self._sensor_checked_t = time.monotonic()
        fault = c.check()
        if fault:
            self._distrust_sensor(f'second sensor publisher: {fault}')
        return fault

    def _sensor_publishers_ok(self) -> None:
        """Called per /pam/sensor message: raises while a second publisher is seen."""
        if self.sensor_commander is None:
            return
        c = self.sensor_commander
        fault = c.fault                     # count_publishers: ~6 us, on every message
        if (self.count_publishers(c.topic) > 1 if fault is None
                else time.monotonic() - self._sensor_checked_t >= SENSOR_COMMANDER_MIN_PERIOD_S):
            fault = self._check_sensor_commander()
        if fault:
            raise ValidationError('commander', fault)

    def _check_plant(self, cmd: np.ndarray, meas: np.ndarray, dt: float, new: bool) -> None:
        """One tick of the plant check (loop thread, outside the lock)."""
        chk = self.plant_check
        if chk is None or self.sensor_distrusted is not None:
            return
        fault = chk.step(cmd, meas, dt, new)
        if fault:
            self._distrust_sensor(fault)

    def _state_honest(self) -> bool:
        """Whether the measurement of this tick may go out on /pam/state: the sensor is
        trusted and the plant check has no residual on it (a spoof is withheld from its first
        sample, before the trip). Counts the withheld ones."""
        chk = self.plant_check
        if self.sensor_distrusted is None and (chk is None or not chk.suspect):
            return True
        self.state_withheld += 1
        return False

    def _distrust_sensor(self, fault: str) -> None:
        with self._lock:
            if self.sensor_distrusted is not None or self.supervisor is None:
                return
            self.sensor_distrusted = fault
            self.supervisor.trigger_estop(fault, vent=True)
        self.get_logger().error(f'e-stop latched, venting, sensor distrusted: {fault}')

    def _trust_sensor_again(self) -> None:
        """After an operator's e-stop reset: follow the sensor again, re-seed the model."""
        with self._lock:
            self.sensor_distrusted = None
            if self.plant_check is not None and self._meas is not None:
                self.plant_check.reset(self._meas)

    def _diag_sensor(self):
        vals = {'plant_check': self.plant_check_text, 'state_withheld': self.state_withheld}
        if self.plant_check is not None:
            vals.update(self.plant_check.status())
        c = self.sensor_commander
        if c is not None:
            vals.update({f'sensor {k}': v for k, v in c.status().items()})
        if self.sensor_distrusted is not None:
            return Diagnostics.ERROR, (f'sensor distrusted, /pam/state withheld: '
                                       f'{self.sensor_distrusted}'), vals
        if c is not None and c.faults_seen:
            return Diagnostics.WARN, f'one sensor publisher now; seen before: {c.first_fault}', \
                vals
        return Diagnostics.OK, f'sensor trusted; plant check {self.plant_check_text}', vals
