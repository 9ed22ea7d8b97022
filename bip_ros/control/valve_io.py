"""The PAM driver's hardware boundary: write valve commands, read muscle pressures.

ROS-free. The driver (``bip_ros.ros.nodes.pam_driver``) calls, from its 500 Hz control thread and
only from that thread:

- ``read_pressures() -> (stamp, pa)`` once per tick, before computing the command;
- ``write_valves(cmd_pa)`` once per tick with the clamped valve command;
- ``set_command_timeout(seconds)`` once at configure, before the first ``write_valves``: arm
  the device-side watchdog (the board itself goes to its safe state when no valve command
  arrives for ``seconds``: the driver died, froze or lost the bus). Returns whether the device
  has one; the default implementation has none (returns False, the driver warns);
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
import math
from collections.abc import Sequence

import numpy as np

__all__ = ['CommandTimeout', 'ValveIO', 'ValveIOError']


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

    def set_command_timeout(self, seconds: float) -> bool:
        """Arm the device-side command watchdog: with no ``write_valves`` for ``seconds`` the
        device goes to its safe state by itself (and stays there until the next command).

        Return True when armed. Override it for a board that has one (docs/VALVE_IO.md: analog
        board, EtherCAT terminal, valve terminal); this default has none and returns False."""
        return False

    @abc.abstractmethod
    def vent(self) -> None:
        """Put the valves into their safe state now (e.g. command the rest pressure or exhaust);
        called once at shutdown after the software ramp to safe."""

    def close(self) -> None:
        """Release the device. Idempotent."""


class CommandTimeout:
    """A device-side command watchdog (what a valve board does when its master goes silent).

    ``feed(now, cmd)`` records a valid command; ``command(now)`` is the command the valves
    apply at ``now``: the last one fed, or ``safe`` once ``timeout_s`` passed without a feed.
    Armed by the first feed (before it the device holds its power-up state: ``initial``).
    ``timeouts`` counts the times it fell to ``safe``; ``timed_out`` says whether it is there
    now. ``timeout_s`` None or <= 0 disarms it (the valves hold their last command).
    Times are seconds of one monotonic clock.
    """

    def __init__(self, safe, initial, timeout_s: float | None = None) -> None:
        self.safe = np.array(safe, dtype=float)
        self._cmd = np.array(initial, dtype=float)
        self._last: float | None = None
        self.timeout_s: float | None = None
        self.set_timeout(timeout_s)
        self.timeouts = 0
        self.timed_out = False

    def set_timeout(self, timeout_s: float | None) -> None:
        """Arm with ``timeout_s`` seconds (None or <= 0: disarm)."""
        if timeout_s is not None and not math.isfinite(float(timeout_s)):
            raise ValueError(f'command timeout must be finite, got {timeout_s!r}')
        self.timeout_s = float(timeout_s) if timeout_s and timeout_s > 0 else None

    def feed(self, now: float, cmd) -> None:
        self._cmd = np.array(cmd, dtype=float)
        self._last = float(now)
        self.timed_out = False

    def expires_at(self) -> float:
        """When the watchdog fires (``inf`` when disarmed, not yet fed, or fired)."""
        if self.timeout_s is None or self._last is None or self.timed_out:
            return math.inf
        return self._last + self.timeout_s

    def age(self, now: float) -> float:
        """Seconds since the last command (``inf`` before the first)."""
        return math.inf if self._last is None else float(now) - self._last

    def command(self, now: float) -> np.ndarray:
        """The command in force at ``now`` (a copy)."""
        if not self.timed_out and now > self.expires_at():
            self.timed_out = True
            self.timeouts += 1
        return (self.safe if self.timed_out else self._cmd).copy()
