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

from bip_ros.control.valve_io import ValveIO, ValveIOError
from bip_ros.sim.plant import PamPlant, PlantParams

__all__ = ['LoopbackValveIO']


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
