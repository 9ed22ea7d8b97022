"""The in-process plant behind the driver's hardware boundary (``backend: internal``).

:class:`LoopbackValveIO` closes the loop in-process on a simulated :class:`PamPlant`: tests and
CPU-light headless runs, no DDS traffic at 500 Hz. ROS-free; the contract it implements is
:class:`bip_ros.control.valve_io.ValveIO`.
"""
from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence

import numpy as np

from bip_ros.control.valve_io import CommandTimeout, ValveIO, ValveIOError
from bip_ros.sim.plant import PamPlant, PlantParams

__all__ = ['LoopbackValveIO']


class LoopbackValveIO(ValveIO):
    """An in-process :class:`PamPlant` behind the :class:`ValveIO` interface.

    Each ``read_pressures`` advances the plant by the monotonic time elapsed since the
    previous read with the last written command (the valve holds its last command), so the
    plant sees the same measured time steps as the driver. ``vent`` commands ``safe_pa``.

    Device-side watchdog (:meth:`set_command_timeout`, :class:`CommandTimeout`): once armed,
    no ``write_valves`` for the timeout makes the simulated valves go to ``safe_pa`` by
    themselves from that instant of plant time (``watchdog.timeouts`` counts it), as a board
    whose master died would; the next write takes over again.
    """

    def __init__(self, muscle_names: Sequence[str], params: PlantParams | None = None,
                 p0=0.0, safe_pa=0.0, clock: Callable[[], float] = time.monotonic,
                 seed: int | None = None) -> None:
        super().__init__(muscle_names)
        self.plant = PamPlant(params if params is not None else PlantParams.load(), n=self.n,
                              p0=p0, seed=seed)
        self._clock = clock
        self._safe = np.broadcast_to(np.asarray(safe_pa, dtype=float), (self.n,)).copy()
        self.watchdog = CommandTimeout(
            self._safe, np.broadcast_to(np.asarray(p0, dtype=float), (self.n,)))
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
            self.watchdog.feed(self._clock(), cmd)
            self.writes += 1

    def set_command_timeout(self, seconds: float) -> bool:
        with self._lock:
            self.watchdog.set_timeout(seconds)
        return True

    def read_pressures(self) -> tuple[float, np.ndarray]:
        with self._lock:
            if self.closed:
                raise ValveIOError('device closed')
            now = self._clock()
            if self._last_t is not None and now > self._last_t:
                self._advance(self._last_t, min(now, self._last_t + 0.05))
                self._stamp = now
            self._last_t = now
            return self._stamp, self._meas.copy()

    def _advance(self, t0: float, t1: float) -> None:
        """Step the plant from ``t0`` to ``t1`` with the command in force, switching to the
        safe command at the instant the watchdog fires."""
        expiry = self.watchdog.expires_at()
        if t0 < expiry < t1:
            self.plant.step(self.watchdog.command(t0), expiry - t0)
            t0 = expiry
        self._meas = self.plant.step(self.watchdog.command(t1), t1 - t0)

    def vent(self) -> None:
        with self._lock:
            self.watchdog.feed(self._clock(), self._safe)
            self.watchdog.set_timeout(None)
            self.vented = True

    def close(self) -> None:
        with self._lock:
            self.closed = True
