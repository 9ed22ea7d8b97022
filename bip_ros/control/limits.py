"""Per-muscle pressure limits and rate limits: the PAM driver's last line of defence.

Everything here is vectorised over the ``n`` muscles and ROS-free. Units: pressures are gauge
pressures in Pa, rates in Pa/s, times in s.

The invariant :class:`PressureLimiter` guarantees, on every call to :meth:`PressureLimiter.apply`
whatever the input (NaN, inf, wrong shape, non-numeric, any ``dt``)::

    min_pa <= out <= max_pa                          (per muscle)
    |out - previous_out| <= max_rate_pa_s * dt_used  (per muscle)

where ``dt_used = min(dt, max_dt_s)`` for a finite positive ``dt`` and ``0`` otherwise.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _as_vector(value, name: str, n: int | None) -> np.ndarray:
    """``value`` as a finite 1-D float array (a scalar is broadcast to ``n`` when ``n`` is known)."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ValueError(f'{name}: not numeric ({exc})') from None
    if arr.ndim == 0 and n is not None:
        arr = np.full(n, float(arr))
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f'{name}: expected a non-empty 1-D array, got shape {arr.shape}')
    if n is not None and arr.size != n:
        raise ValueError(f'{name}: expected {n} values (one per muscle), got {arr.size}')
    if not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.isfinite(arr)).tolist()
        raise ValueError(f'{name}: non-finite values at muscle indices {bad}')
    return arr


@dataclass
class LimiterCounters:
    """How often each limit acted, counted per muscle-entry (a call clamping 3 muscles adds 3).

    ``clamp_hits``: finite targets outside [min, max]; ``rate_hits``: entries slowed by the rate
    limit; ``nonfinite_hits``: NaN/inf entries (held at the previous output); ``shape_hits``: whole
    calls rejected because the target was not ``n`` numbers (all muscles held); ``dt_hits``: calls
    whose ``dt`` was non-finite or <= 0 (no change allowed) or above ``max_dt_s`` (capped);
    ``reseed_hits``: muscles lowered to their measured pressure by :meth:`PressureLimiter.reseed`.
    """

    clamp_hits: int = 0
    rate_hits: int = 0
    nonfinite_hits: int = 0
    shape_hits: int = 0
    dt_hits: int = 0
    reseed_hits: int = 0


class PressureLimiter:
    """Clamp pressure commands to per-muscle [min, max] and limit their rate of change.

    Parameters (all per muscle, shape ``(n,)``; a scalar is broadcast when another argument
    fixes ``n``):
        min_pa, max_pa: lowest / highest allowed command, Pa gauge.
        max_rate_pa_s: largest allowed change of the command, Pa/s, > 0.
        safe_pa: rest/vent pressure, Pa gauge, within [min, max]; the initial output.
        max_dt_s: a ``dt`` above this (s) is capped to it, so a late tick cannot authorise a big
            jump; default 0.05 s (25 ticks at the 500 Hz driver rate).

    Raises ``ValueError`` with a one-line message on inconsistent or non-finite limits.
    """

    def __init__(self, min_pa, max_pa, max_rate_pa_s, safe_pa, max_dt_s: float = 0.05) -> None:
        sizes = [np.size(v) for v in (min_pa, max_pa, max_rate_pa_s, safe_pa)]
        n = max(sizes) if max(sizes) > 1 else None
        self.min_pa = _as_vector(min_pa, 'min_pa', n)
        n = self.min_pa.size
        self.max_pa = _as_vector(max_pa, 'max_pa', n)
        self.max_rate_pa_s = _as_vector(max_rate_pa_s, 'max_rate_pa_s', n)
        self.safe_pa = _as_vector(safe_pa, 'safe_pa', n)
        for arr in (self.min_pa, self.max_pa, self.max_rate_pa_s, self.safe_pa):
            arr.setflags(write=False)
        bad = np.flatnonzero(self.min_pa > self.max_pa)
        if bad.size:
            raise ValueError(f'min_pa > max_pa at muscle indices {bad.tolist()}')
        bad = np.flatnonzero((self.safe_pa < self.min_pa) | (self.safe_pa > self.max_pa))
        if bad.size:
            raise ValueError(f'safe_pa outside [min_pa, max_pa] at muscle indices {bad.tolist()}')
        bad = np.flatnonzero(self.max_rate_pa_s <= 0)
        if bad.size:
            raise ValueError(f'max_rate_pa_s must be > 0, not at muscle indices {bad.tolist()}')
        if not (np.isfinite(max_dt_s) and max_dt_s > 0):
            raise ValueError(f'max_dt_s must be finite and > 0, got {max_dt_s!r}')
        self.max_dt_s = float(max_dt_s)
        self.counters = LimiterCounters()
        self._out = self.safe_pa.copy()

    @property
    def n(self) -> int:
        """Number of muscles."""
        return self.min_pa.size

    @property
    def output(self) -> np.ndarray:
        """The last command (a copy), Pa."""
        return self._out.copy()

    # Convenience read-outs of the counters, as the brief's names.
    @property
    def clamp_hits(self) -> int:
        return self.counters.clamp_hits

    @property
    def rate_hits(self) -> int:
        return self.counters.rate_hits

    @property
    def nonfinite_hits(self) -> int:
        return self.counters.nonfinite_hits

    def reset(self, p=None) -> np.ndarray:
        """Set the previous output to ``p`` (Pa, clamped to [min, max]) or to ``safe_pa``.

        Use at start-up with the measured pressures so the first commands do not jump. Counters
        are kept. Raises ``ValueError`` when ``p`` is not ``n`` finite numbers.
        """
        if p is None:
            self._out = self.safe_pa.copy()
        else:
            self._out = np.clip(_as_vector(p, 'reset pressure', self.n), self.min_pa, self.max_pa)
        return self.output

    def reseed(self, measured, mask) -> np.ndarray:
        """Lower the previous output of the muscles in ``mask`` to ``measured`` (clamped to
        [min, max]; never raised): after a stall the device vented, and the command must climb
        back from where the muscle is, at the rate limit (:class:`StallReseed`). Returns the
        output."""
        sel = np.asarray(mask, dtype=bool) & np.isfinite(np.asarray(measured, dtype=float))
        low = np.clip(np.where(sel, measured, self._out), self.min_pa, self.max_pa)
        self.counters.reseed_hits += int(np.count_nonzero(sel))
        self._out = np.minimum(self._out, low)
        return self.output

    def step_allowed(self, dt: float) -> np.ndarray:
        """Largest per-muscle change (Pa) allowed over ``dt`` seconds after sanitising ``dt``."""
        return self.max_rate_pa_s * self._dt_used(dt, count=False)

    def _dt_used(self, dt, count: bool) -> float:
        try:
            dt = float(dt)
        except (TypeError, ValueError, OverflowError):
            dt = float('nan')
        if not np.isfinite(dt) or dt <= 0.0:
            if count:
                self.counters.dt_hits += 1
            return 0.0
        if dt > self.max_dt_s:
            if count:
                self.counters.dt_hits += 1
            return self.max_dt_s
        return dt

    def apply(self, target, dt) -> np.ndarray:
        """Limited command (n,) Pa for a desired ``target`` (n,) Pa after ``dt`` seconds.

        Never raises on bad input: non-finite entries (and a target of the wrong shape or type,
        entirely) hold the previous output; ``dt`` non-finite or <= 0 allows no change; ``dt`` is
        capped at ``max_dt_s``. Returns a copy of the new output.
        """
        prev = self._out
        try:
            tgt = np.array(target, dtype=float).reshape(-1)
            ok_shape = tgt.size == self.n
        except (TypeError, ValueError, OverflowError):
            ok_shape = False
        if not ok_shape:
            self.counters.shape_hits += 1
            tgt = prev.copy()
        finite = np.isfinite(tgt)
        n_bad = int(self.n - np.count_nonzero(finite))
        if n_bad:
            self.counters.nonfinite_hits += n_bad
            tgt = np.where(finite, tgt, prev)
        clipped = np.clip(tgt, self.min_pa, self.max_pa)
        self.counters.clamp_hits += int(np.count_nonzero(clipped != tgt))
        step = self.max_rate_pa_s * self._dt_used(dt, count=True)
        delta = clipped - prev
        limited = np.abs(delta) > step
        self.counters.rate_hits += int(np.count_nonzero(limited))
        out = np.where(limited, prev + np.clip(delta, -step, step), clipped)
        # prev and clipped both lie in [min, max], so out does too; the clip only guards rounding.
        self._out = np.clip(out, self.min_pa, self.max_pa)
        return self._out.copy()


#: a muscle is re-seeded when measured this far below the command (12.5 sigma of the 800 Pa
#: sensor noise: never from noise alone; a vent of a muscle away from rest is far more)
RESEED_MARGIN_PA = 10_000.0
#: after a gap, measurements of this long are candidates (covers the late, pre-stall
#: messages delivered first on resume, accepted up to ``sensor_max_age_s`` 0.2 s old)
RESEED_WINDOW_S = 0.5


class StallReseed:
    """The rule that keeps the rate limit across a stall of the controller.

    While the driver is stopped (SIGSTOP, a long GC pause, CPU steal) its limiter output does
    not move, but the device watchdog vents the plant. On resume a PID that follows the old
    output refills the muscles at the valve's rate (4 MPa/s), not at ``max_rate_pa_s``. So:
    a control tick with ``dt > gap_s`` (the device timeout) opens a window of ``window_s``;
    during it each new measurement that lies more than ``margin_pa`` *below* the limiter's
    output selects that muscle to be re-seeded from the measurement (and its PID integrator
    cleared), so the command climbs back at the rate limit. A muscle re-seeded in this window
    is selected again only when it is measured another ``margin_pa`` lower (the plant keeps
    venting for its dead time after the resume: the command follows it down to the bottom
    instead of the PID pulling it up from there), never while it climbs. Only downwards: a
    measurement above the command (stuck valve, spoof) never raises it. ROS-free; the driver
    calls :meth:`select` every tick (``bip_ros.ros.driver_device``), the unit chain likewise.
    """

    def __init__(self, gap_s: float, margin_pa: float = RESEED_MARGIN_PA,
                 window_s: float = RESEED_WINDOW_S) -> None:
        if not (np.isfinite(gap_s) and gap_s > 0 and margin_pa >= 0 and window_s > 0):
            raise ValueError('stall reseed: gap_s, window_s > 0 and margin_pa >= 0 required')
        self.gap_s, self.margin_pa, self.window_s = float(gap_s), float(margin_pa), \
            float(window_s)
        self.until: float | None = None     # end of the open window (the tick clock)
        self._floor: np.ndarray | None = None    # last re-seed per muscle (nan: none)
        self.gaps = 0                       # ticks that opened a window
        self.reseeded = 0                   # muscle re-seeds in all

    def select(self, now: float, dt: float, output, measured, new: bool) -> np.ndarray:
        """Muscles (bool mask) to re-seed at this tick; all False outside a window."""
        out = np.asarray(output, dtype=float)
        if np.isfinite(dt) and dt > self.gap_s:
            self.until, self._floor = now + self.window_s, np.full(out.shape, np.nan)
            self.gaps += 1
        if self.until is None or now > self.until or not new or measured is None:
            if self.until is not None and now > self.until:
                self.until = None
            return np.zeros(out.shape, dtype=bool)
        meas = np.asarray(measured, dtype=float)
        with np.errstate(invalid='ignore'):
            lower = np.isnan(self._floor) | (meas < self._floor - self.margin_pa)
        mask = (meas < out - self.margin_pa) & np.isfinite(meas) & lower
        self._floor = np.where(mask, meas, self._floor)
        self.reseeded += int(np.count_nonzero(mask))
        return mask


def clamp_valve(cmd, lo, hi) -> np.ndarray:
    """Clamp a valve command (any unit, e.g. a normalised opening in [-1, 1]) to [lo, hi].

    ``lo``/``hi`` are scalars or per-muscle arrays. Non-finite entries become the neutral value
    ``clip(0, lo, hi)`` (a closed valve when 0 is allowed) rather than propagating NaN to hardware.
    """
    c = np.array(cmd, dtype=float)
    lo_a = np.asarray(lo, dtype=float)
    hi_a = np.asarray(hi, dtype=float)
    if np.any(lo_a > hi_a):
        raise ValueError('clamp_valve: lo > hi')
    neutral = np.clip(np.zeros_like(c), lo_a, hi_a)
    c = np.where(np.isfinite(c), c, neutral)
    return np.clip(c, lo_a, hi_a)


def valve_bounds(out_min, out_max, max_pa) -> tuple[np.ndarray, np.ndarray]:
    """Per-muscle valve command bounds ``(lo, hi)`` of the PAM driver, Pa.

    ``hi = min(out_max, max_pa)``: no valve command above a muscle's limit. A valve whose
    command is the pressure it establishes (docs/VALVE_IO.md) then cannot fill the muscle
    above ``max_pa`` whatever the controller does (its lag and play follow the command from
    below), so the closed loop may overshoot a target but never the limit. ``lo = out_min``.
    Use ``hi`` as the PID's own ``out_max`` too (conditional integration: no windup).
    """
    hi = np.minimum(np.asarray(out_max, dtype=float), _as_vector(max_pa, 'max_pa', None))
    lo = np.full(hi.shape, float(out_min))
    if np.any(lo > hi):
        raise ValueError('valve bounds: out_min above a muscle limit')
    return lo, hi
