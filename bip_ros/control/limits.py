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
    whose ``dt`` was non-finite or <= 0 (no change allowed) or above ``max_dt_s`` (capped).
    """

    clamp_hits: int = 0
    rate_hits: int = 0
    nonfinite_hits: int = 0
    shape_hits: int = 0
    dt_hits: int = 0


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
