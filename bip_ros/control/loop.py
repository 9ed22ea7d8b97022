"""A fixed-rate loop on its own thread with absolute deadlines and measured time steps.

ROS-free. ``DeadlineLoop(period_s, step)`` calls ``step(now, dt)`` every ``period_s`` seconds of
``time.monotonic()``: the next deadline is ``previous deadline + period`` (no drift from the
time ``step`` takes), ``dt`` is the measured time since the previous call (so a late tick
hands the controller the real, longer step). When a tick starts more than
``max_late_periods`` periods after its deadline (the machine stalled), the schedule is
resynchronised to now instead of bursting through the missed ticks, and ``overruns`` counts it.

``stats()`` gives the achieved rate and the p50/p99 of the measured periods over a window.

``Pacer(period_s)`` keeps a rate for work triggered by events instead of a timer (bip_node
publishes a trajectory from the hand observation itself, not from a free-running timer whose
phase against the 30 Hz hand stream would add 0-33 ms of latency).
"""
from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np

__all__ = ['DeadlineLoop', 'LoopStats', 'Pacer']


class LoopStats:
    """Sliding window of measured periods (s) plus counters; thread-safe enough for read-outs."""

    def __init__(self, window: int = 1000) -> None:
        self._dts = np.zeros(int(window))
        self._n = 0
        self.ticks = 0
        self.overruns = 0
        self.errors = 0
        self.t_start: float | None = None
        self.t_last: float | None = None

    def add(self, dt: float) -> None:
        self._dts[self._n % self._dts.size] = dt
        self._n += 1

    def summary(self) -> dict:
        k = min(self._n, self._dts.size)
        d = self._dts[:k].copy() if k else np.zeros(0)
        out = {'ticks': self.ticks, 'overruns': self.overruns, 'errors': self.errors}
        if k:
            out['rate_hz'] = float(1.0 / np.mean(d)) if np.mean(d) > 0 else 0.0
            out['period_p50_ms'] = float(np.percentile(d, 50) * 1e3)
            out['period_p99_ms'] = float(np.percentile(d, 99) * 1e3)
            out['period_max_ms'] = float(np.max(d) * 1e3)
        else:
            out.update(rate_hz=0.0, period_p50_ms=0.0, period_p99_ms=0.0, period_max_ms=0.0)
        return out


class DeadlineLoop:
    """Run ``step(now, dt)`` at ``1 / period_s`` Hz on a daemon thread (see the module doc).

    ``step`` exceptions are counted in ``stats.errors`` and passed to ``on_error`` (if given);
    the loop keeps running. ``dt`` of the first call is ``period_s``.
    """

    def __init__(self, period_s: float, step: Callable[[float, float], None], *,
                 max_late_periods: float = 5.0, name: str = 'deadline-loop',
                 on_error: Callable[[BaseException], None] | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if not (np.isfinite(period_s) and period_s > 0):
            raise ValueError(f'period_s must be finite and > 0, got {period_s!r}')
        if not (np.isfinite(max_late_periods) and max_late_periods >= 1):
            raise ValueError(f'max_late_periods must be >= 1, got {max_late_periods!r}')
        self.period_s = float(period_s)
        self.max_late_periods = float(max_late_periods)
        self._step = step
        self._on_error = on_error
        self._clock = clock
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self.stats = LoopStats()

    def start(self) -> None:
        self._thread.start()

    @property
    def running(self) -> bool:
        return self._thread.is_alive() and not self._stop.is_set()

    def stop(self, timeout: float = 1.0) -> None:
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout)

    def _run(self) -> None:
        clock, period = self._clock, self.period_s
        nxt = clock()
        last = None
        self.stats.t_start = nxt
        while not self._stop.is_set():
            now = clock()
            wait = nxt - now
            if wait > 0:
                # Event.wait sleeps with sub-ms granularity on Linux and wakes at once on stop.
                if self._stop.wait(wait):
                    break
                now = clock()
            if now - nxt > self.max_late_periods * period:
                self.stats.overruns += 1
                nxt = now            # resync: do not burst through the missed ticks
            dt = period if last is None else now - last
            last = now
            if self.stats.ticks:
                self.stats.add(dt)
            self.stats.ticks += 1
            self.stats.t_last = now
            try:
                self._step(now, dt)
            except Exception as exc:  # noqa: BLE001 - one bad tick must not end the loop
                self.stats.errors += 1
                if self._on_error is not None:
                    try:
                        self._on_error(exc)
                    except Exception:  # noqa: BLE001
                        pass
            nxt += period


class Pacer:
    """A rate kept by events: ``due(now)`` says whether the next event may be sent, ``sent(now)``
    books one. ``now`` is in seconds (``time.monotonic()``).

    The schedule advances by whole periods, so 30 Hz events paced to 10 Hz send every third
    one, 10 Hz on average with no drift. An event up to ``early_fraction`` of a period before
    its slot counts as due (jitter of the events must not push a send to the next event); a
    send more than one period after its slot restarts the schedule from that send.
    """

    def __init__(self, period_s: float, early_fraction: float = 0.25) -> None:
        if not (isinstance(period_s, (int, float)) and np.isfinite(period_s) and period_s > 0):
            raise ValueError(f'period_s must be finite and > 0, got {period_s!r}')
        if not 0.0 <= early_fraction < 1.0:
            raise ValueError(f'early_fraction must be in [0, 1), got {early_fraction!r}')
        self.period_s = float(period_s)
        self.early_s = float(early_fraction) * self.period_s
        self._next: float | None = None     # the next slot; None: the first event is due

    def due(self, now: float) -> bool:
        return self._next is None or now >= self._next - self.early_s

    def sent(self, now: float) -> None:
        if self._next is None or now - self._next > self.period_s:
            self._next = now + self.period_s
        else:
            self._next = max(self._next, now - self.early_s) + self.period_s

    def reset(self) -> None:
        """The next event is due at once (a new interaction, a new rate)."""
        self._next = None
