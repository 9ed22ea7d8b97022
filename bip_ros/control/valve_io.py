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

Only the contract lives here (control sits below sim); the in-process plant IO of the driver's
``internal`` backend is :class:`bip_ros.sim.loopback_io.LoopbackValveIO`.
"""
from __future__ import annotations

import abc
from collections.abc import Sequence

import numpy as np

__all__ = ['ValveIO', 'ValveIOError']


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
