"""The PAM driver's hardware boundary: write valve commands, read muscle pressures.

ROS-free. The driver (``bip_ros.ros.nodes.pam_driver``) calls, from its 500 Hz control thread and
only from that thread:

- ``read_pressures() -> (stamp, pa)`` once per tick, before computing the command;
- ``write_valves(cmd_pa)`` once per tick with the clamped valve command;
- ``vent()`` once on shutdown, after the command has been ramped to the safe pressure;
- ``close()`` last (release the device; idempotent).

Units: pressures are gauge Pa, one entry per muscle in the order of ``muscle_names``
(``config/muscles.yaml``); ``stamp`` is seconds of ``time.monotonic()`` at which the
pressures were sampled. See docs/VALVE_IO.md for how to write an implementation for a real
board (EtherCAT, analog I/O card).

:class:`LoopbackValveIO` closes the loop in-process on a simulated :class:`PamPlant`
(driver backend ``internal``): tests and CPU-light headless runs, no DDS traffic at 500 Hz.
"""
from __future__ import annotations

import abc
import threading
import time
from collections.abc import Callable, Sequence

import numpy as np

from bip_ros.sim.plant import PamPlant, PlantParams

__all__ = ['ValveIO', 'ValveIOError', 'LoopbackValveIO']


class ValveIOError(RuntimeError):
    """The device failed (one-line message); the driver counts it and treats the tick as a
    missing measurement (the stale-measurement watchdog then ramps to safe)."""


class ValveIO(abc.ABC):
    """Abstract valve/sensor interface of ``n`` muscles. Implementations must not block for
    longer than a fraction of the control period (2 ms at 500 Hz)."""

    def __init__(self, muscle_names: Sequence[str]) -> None:
        self.muscle_names = tuple(muscle_names)

    @property
    def n(self) -> int:
        return len(self.muscle_names)

    @abc.abstractmethod
    def write_valves(self, cmd_pa: np.ndarray) -> None:
        """Send one valve command per muscle (Pa gauge, already clamped and finite)."""

    @abc.abstractmethod
    def read_pressures(self) -> tuple[float, np.ndarray]:
        """The latest pressure sample: ``(monotonic stamp s, pressures (n,) Pa)``.

        Return the same stamp again when no new sample exists; raise :class:`ValveIOError`
        on a device error. The driver validates the values (NaN, range)."""

    @abc.abstractmethod
    def vent(self) -> None:
        """Put the valves into their safe state now (e.g. command the rest pressure or exhaust);
        called once at shutdown after the software ramp to safe."""

    def close(self) -> None:
        """Release the device. Idempotent."""


class LoopbackValveIO(ValveIO):
    """An in-process :class:`PamPlant` behind the :class:`ValveIO` interface.

    Each ``read_pressures`` advances the plant by the monotonic time elapsed since the
    previous read with the last written command (the valve holds its last command), so the
    plant sees the same measured time steps as the driver. ``vent`` commands ``safe_pa``.
    """

    def __init__(self, muscle_names: Sequence[str], params: PlantParams | None = None,
                 p0=0.0, safe_pa=0.0, clock: Callable[[], float] = time.monotonic,
                 seed: int | None = None) -> None:
        super().__init__(muscle_names)
        self.plant = PamPlant(params if params is not None else PlantParams.load(), n=self.n,
                              p0=p0, seed=seed)
        self._clock = clock
        self._cmd = np.broadcast_to(np.asarray(p0, dtype=float), (self.n,)).copy()
        self._safe = np.broadcast_to(np.asarray(safe_pa, dtype=float), (self.n,)).copy()
        self._last_t: float | None = None
        self._stamp = clock()
        self._meas = self.plant.measure()
        self._lock = threading.Lock()
        self.closed = False
        self.vented = False
        self.writes = 0

    def write_valves(self, cmd_pa: np.ndarray) -> None:
        cmd = np.asarray(cmd_pa, dtype=float)
        if cmd.shape != (self.n,):
            raise ValveIOError(f'write_valves: expected {self.n} commands, got {cmd.shape}')
        with self._lock:
            self._cmd = cmd.copy()
            self.writes += 1

    def read_pressures(self) -> tuple[float, np.ndarray]:
        with self._lock:
            if self.closed:
                raise ValveIOError('device closed')
            now = self._clock()
            if self._last_t is not None and now > self._last_t:
                self._meas = self.plant.step(self._cmd, min(now - self._last_t, 0.05))
                self._stamp = now
            self._last_t = now
            return self._stamp, self._meas.copy()

    def vent(self) -> None:
        with self._lock:
            self._cmd = self._safe.copy()
            self.vented = True

    def close(self) -> None:
        with self._lock:
            self.closed = True
