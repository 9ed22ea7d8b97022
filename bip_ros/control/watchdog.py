"""Staleness watchdogs, the e-stop latch and the bounded ramp to the safe pressure.

ROS-free and deterministic: every method takes the current time ``now`` (s, one monotonic clock,
e.g. the node's clock in seconds) instead of reading a clock. Pressures are gauge Pa.

States of :class:`SafetySupervisor` (:class:`SafetyState`):

- ``OK``: all sources fresh; the command follows the reference through the limiter.
- ``RAMP_TO_SAFE``: a fault is present (or cleared for less than ``recover_hold_s``); the command
  ramps linearly from the command at the moment of the trip to ``safe_pa`` over ``ramp_time_s``,
  through the limiter (so the rate limit and [min, max] still hold).
- ``SAFE``: the ramp is finished and the command equals ``safe_pa``; waiting for recovery.
- ``ESTOP``: the e-stop is latched; same ramp to safe; left only through :meth:`reset_estop`.
  An overpressure trip vents: the ramp is skipped and the command falls to ``safe_pa`` at the
  limiter's rate limit.

:attr:`SafetySupervisor.state_since` says since when (``now`` of the tick) the state holds, so
a node can report how long it has sat in a fault.
"""
from __future__ import annotations

import enum
import math

import numpy as np

from bip_ros.control.limits import PressureLimiter


class SafetyState(enum.Enum):
    """Supervisor state; see the module docstring."""

    OK = 'ok'
    RAMP_TO_SAFE = 'ramp_to_safe'
    SAFE = 'safe'
    ESTOP = 'estop'


def _finite(x) -> bool:
    try:
        return math.isfinite(float(x))
    except (TypeError, ValueError, OverflowError):
        return False


class Staleness:
    """Is a stream fresh? ``stale(now)`` is True when nothing arrived within ``timeout_s`` seconds.

    A stream never fed is stale. A non-finite ``now`` is ignored by :meth:`feed` and reads as stale.
    A negative age (``now`` earlier than the last feed: the clock jumped back) reads as stale too,
    the safe answer.
    """

    def __init__(self, timeout_s: float) -> None:
        if not (_finite(timeout_s) and timeout_s > 0):
            raise ValueError(f'timeout_s must be finite and > 0, got {timeout_s!r}')
        self.timeout_s = float(timeout_s)
        self._last: float | None = None

    def feed(self, now: float) -> None:
        """Record an arrival at ``now`` (s)."""
        if _finite(now):
            self._last = float(now)

    def reset(self) -> None:
        """Forget all arrivals (stale again)."""
        self._last = None

    def age(self, now: float) -> float:
        """Seconds since the last arrival (``inf`` if never fed or ``now`` is not finite)."""
        if self._last is None or not _finite(now):
            return math.inf
        return float(now) - self._last

    def stale(self, now: float) -> bool:
        """True unless ``0 <= age(now) <= timeout_s``."""
        age = self.age(now)
        return not (0.0 <= age <= self.timeout_s)


class SafetySupervisor:
    """Combine watchdogs and the e-stop latch into one pressure target per control tick.

    Args:
        limiter: the driver's :class:`PressureLimiter`; the supervisor owns its output (every
            command goes through ``limiter.apply``) and ramps to ``limiter.safe_pa``.
        reference_timeout_s: the reference (``/pam/reference``, 10 Hz) is stale after this, s.
        state_timeout_s: the measured pressures (``/pam/state``, >= 100 Hz) are stale after this, s.
        ramp_time_s: duration of the linear ramp to the safe pressure, s (> 0). The rate limit
            may make it slower: the time to safe is ``max(ramp_time_s, |p - safe| / max_rate)``.
        recover_hold_s: faults must be absent this long (s, >= 0) before ``OK`` resumes.
        overpressure_pa: optional per-muscle (or scalar) measured-pressure ceiling, Pa;
            ``overpressure_samples`` consecutive measurements above it (of one muscle) latch the
            e-stop (reason ``overpressure``) and vent (no ramp: down at the rate limit).
        overpressure_samples: consecutive samples above the ceiling that trip (>= 1; 1: any
            single sample; more rides through isolated sensor spikes).

    Fault sources: stale reference, stale measured pressures, tracking lost
    (:meth:`set_tracking`), e-stop latched (:meth:`trigger_estop` or overpressure). All but the
    e-stop clear by themselves when the source is fresh again.
    """

    def __init__(self, limiter: PressureLimiter, reference_timeout_s: float,
                 state_timeout_s: float, ramp_time_s: float, recover_hold_s: float = 0.0,
                 overpressure_pa=None, overpressure_samples: int = 1) -> None:
        if not (_finite(ramp_time_s) and ramp_time_s > 0):
            raise ValueError(f'ramp_time_s must be finite and > 0, got {ramp_time_s!r}')
        if not (_finite(recover_hold_s) and recover_hold_s >= 0):
            raise ValueError(f'recover_hold_s must be finite and >= 0, got {recover_hold_s!r}')
        self.limiter = limiter
        self.reference = Staleness(reference_timeout_s)
        self.measured = Staleness(state_timeout_s)
        self.ramp_time_s = float(ramp_time_s)
        self.recover_hold_s = float(recover_hold_s)
        if overpressure_pa is None:
            self.overpressure_pa = None
        else:
            op = np.broadcast_to(np.asarray(overpressure_pa, dtype=float), (limiter.n,)).copy()
            if not np.all(np.isfinite(op)):
                raise ValueError('overpressure_pa must be finite')
            self.overpressure_pa = op
        if not (isinstance(overpressure_samples, int) and overpressure_samples >= 1):
            raise ValueError(f'overpressure_samples must be an int >= 1, got '
                             f'{overpressure_samples!r}')
        self.overpressure_samples = overpressure_samples
        self._over_count = np.zeros(limiter.n, dtype=int)
        self._vent = False          # overpressure: skip the ramp
        self.state_since: float | None = None
        self._tracking_ok = True
        self._overpressure_now = False
        self._estop_reason: str | None = None
        self._state = SafetyState.SAFE
        self._last_now: float | None = None
        self._ramp_t0: float | None = None
        self._ramp_from: np.ndarray | None = None
        self._clear_since: float | None = None

    # ---- inputs -------------------------------------------------------------------------------
    def feed_reference(self, now: float) -> None:
        """A valid reference arrived at ``now`` (validate it before calling)."""
        self.reference.feed(now)

    def feed_state(self, now: float, pressures=None) -> bool:
        """Measured pressures arrived at ``now``; returns False (and does not count as fresh) when
        ``pressures`` is given and is not ``n`` finite numbers. Latches the e-stop when a pressure
        exceeds ``overpressure_pa``."""
        if pressures is not None:
            try:
                p = np.asarray(pressures, dtype=float).reshape(-1)
            except (TypeError, ValueError, OverflowError):
                return False
            if p.size != self.limiter.n or not np.all(np.isfinite(p)):
                return False
            if self.overpressure_pa is not None:
                above = p > self.overpressure_pa
                self._over_count = np.where(above, self._over_count + 1, 0)
                over = np.flatnonzero(self._over_count >= self.overpressure_samples)
                self._overpressure_now = bool(np.any(above))
                if over.size:
                    self.trigger_estop(f'overpressure at muscle indices {over.tolist()}')
                    self._vent = True
        self.measured.feed(now)
        return True

    def reseed(self, measured, mask, now: float) -> np.ndarray:
        """Lower the command of the muscles in ``mask`` to ``measured`` at ``now`` (after a
        stall, :class:`~bip_ros.control.limits.StallReseed`): the limiter output and a running
        ramp's start; the limiter's next step is measured from ``now``, so the command climbs
        back at the rate limit with no late-tick jump. Returns the limiter output."""
        out = self.limiter.reseed(measured, mask)
        if self._ramp_from is not None:
            self._ramp_from = np.minimum(self._ramp_from, out)
        if _finite(now):
            self._last_now = float(now)
        return out

    def set_tracking(self, ok: bool) -> None:
        """Tracking of the human's hand is (not) available; lost tracking ramps to safe."""
        self._tracking_ok = bool(ok)

    def trigger_estop(self, reason: str = 'e-stop', vent: bool = False) -> None:
        """Latch the e-stop (the first reason is kept); ``vent``: skip the ramp, as an
        overpressure trip does (a distrusted sensor: the closed loop cannot ramp)."""
        if self._estop_reason is None:
            self._estop_reason = str(reason)
        if vent:
            self._vent = True

    def reset_estop(self, now: float) -> tuple[bool, str]:
        """Release the e-stop latch if every fault source is fresh at ``now``.

        Returns ``(True, message)`` on release (or when nothing was latched) and ``(False,
        reason)`` while a fault persists. After a release the command still needs
        ``recover_hold_s`` without faults before following the reference, and then moves at the
        rate limit from where it is.
        """
        if self._estop_reason is None:
            return True, 'e-stop was not latched'
        faults = self.faults(now, include_estop=False)
        if faults:
            return False, 'cannot reset e-stop: ' + '; '.join(faults)
        reason = self._estop_reason
        self._estop_reason = None
        self._vent = False
        self._clear_since = None
        self.state_since = None      # the next tick starts the clock of the new state
        self._state = (SafetyState.SAFE if np.allclose(self.limiter.output, self.limiter.safe_pa,
                                                       rtol=0.0, atol=1e-6)
                       else SafetyState.RAMP_TO_SAFE)
        return True, f'e-stop released (was: {reason})'

    # ---- read-outs ----------------------------------------------------------------------------
    @property
    def state(self) -> SafetyState:
        """State after the last :meth:`target` (or reset) call."""
        return self._state

    @property
    def estop_latched(self) -> bool:
        return self._estop_reason is not None

    @property
    def estop_reason(self) -> str | None:
        return self._estop_reason

    def faults(self, now: float, include_estop: bool = True) -> list[str]:
        """Human-readable list of the faults present at ``now`` (empty when all is well)."""
        out = []
        if include_estop and self._estop_reason is not None:
            out.append(f'e-stop latched ({self._estop_reason})')
        if self.reference.stale(now):
            out.append(f'reference stale (age {self.reference.age(now):.3f} s > '
                       f'{self.reference.timeout_s} s)')
        if self.measured.stale(now):
            out.append(f'measured pressures stale (age {self.measured.age(now):.3f} s > '
                       f'{self.measured.timeout_s} s)')
        if not self._tracking_ok:
            out.append('tracking lost')
        if self._overpressure_now:
            out.append('overpressure')
        return out

    def time_to_safe_bound_s(self, from_pa=None) -> float:
        """Upper bound (s) on the time from a trip to the safe pressure, ticks at <= max_dt_s.

        ``max(ramp_time_s, max_i |from_i - safe_i| / max_rate_i)``; ``from_pa`` defaults to the
        worst case over [min, max]. Add the detection latency (timeout + one tick) for the time
        from the last message.
        """
        lim = self.limiter
        if from_pa is None:
            dist = np.maximum(lim.max_pa - lim.safe_pa, lim.safe_pa - lim.min_pa)
        else:
            dist = np.abs(np.asarray(from_pa, dtype=float) - lim.safe_pa)
        return float(max(self.ramp_time_s, float(np.max(dist / lim.max_rate_pa_s))))

    # ---- the control tick ---------------------------------------------------------------------
    def target(self, reference, now: float) -> tuple[np.ndarray, SafetyState]:
        """Command (n,) Pa for this tick and the state; call once per control tick.

        ``reference`` is the latest reference (n,) Pa or None; it is used only in ``OK`` and
        always passes through the limiter. ``dt`` for the limiter is ``now`` minus the previous
        call's ``now`` (0 on the first call or when time does not advance).
        """
        now_ok = _finite(now)
        if now_ok and self._last_now is not None:
            dt = float(now) - self._last_now
        else:
            dt = 0.0
        if now_ok:
            self._last_now = float(now)
        t = self._last_now  # latest finite time, or None
        before = self._state

        faulted = bool(self.faults(now))
        if faulted:
            self._clear_since = None
            if self._state is SafetyState.OK or self._ramp_t0 is None:
                self._start_ramp(t)
        elif self._state is not SafetyState.OK:
            if self._clear_since is None or (t is not None and t < self._clear_since):
                self._clear_since = t
            if t is not None and t - self._clear_since >= self.recover_hold_s:
                self._state = SafetyState.OK
                self._ramp_t0 = None
                self._ramp_from = None
                self._clear_since = None

        if self._state is SafetyState.OK and not faulted:
            ref = self.limiter.output if reference is None else reference
            out = self.limiter.apply(ref, dt)
            self._mark(before, t)
            return out, self._state

        if self._ramp_t0 is None or (t is not None and t < self._ramp_t0):
            self._start_ramp(t)   # clock went back: restart from here, never back towards p0
        frac = 1.0 if self._vent else 0.0
        if t is not None and self._ramp_t0 is not None and not self._vent:
            frac = min(1.0, max(0.0, (t - self._ramp_t0) / self.ramp_time_s))
        safe = self.limiter.safe_pa
        ramp_target = self._ramp_from + (safe - self._ramp_from) * frac
        if frac >= 1.0:
            ramp_target = safe
        out = self.limiter.apply(ramp_target, dt)
        if self._estop_reason is not None:
            self._state = SafetyState.ESTOP
        elif np.allclose(out, safe, rtol=0.0, atol=1e-6):
            self._state = SafetyState.SAFE
        else:
            self._state = SafetyState.RAMP_TO_SAFE
        self._mark(before, t)
        return out, self._state

    def _mark(self, before: SafetyState, t: float | None) -> None:
        if self._state is not before or self.state_since is None:
            self.state_since = t

    def state_age(self, now: float) -> float:
        """Seconds the current state has held at ``now`` (0 before the first tick)."""
        if self.state_since is None or not _finite(now):
            return 0.0
        return max(0.0, float(now) - self.state_since)

    def _start_ramp(self, t: float | None) -> None:
        self._ramp_t0 = t
        self._ramp_from = self.limiter.output
        if self._state is SafetyState.OK:
            self._state = SafetyState.RAMP_TO_SAFE
