"""Validators for what arrives at the nodes (pure Python/numpy, no ROS).

Style: every check either returns the clean value or **raises** :class:`ValidationError`, a
``ValueError`` whose ``reason`` is a short machine-readable code (for :class:`ThrottledCounter`)
and whose message is one human-readable line. Reason codes:

``type``, ``shape``, ``length``, ``nonfinite``, ``range`` (vectors); ``duplicate``, ``unknown``,
``missing`` (names); ``nonfinite``, ``future``, ``stale``, ``out_of_order``, ``duplicate``
(stamps). :class:`RateGuard` and :class:`ThrottledCounter` do not raise; they return booleans.

Units: times and stamps in s, rates in Hz, values in the caller's units (Pa for pressures).
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


class ValidationError(ValueError):
    """A rejected input; ``reason`` is a short code, ``str(err)`` a one-line explanation."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


def check_vector(values, expected_len: int, name: str, lo=None, hi=None) -> np.ndarray:
    """``values`` as a clean float array of shape (expected_len,), or raise ValidationError.

    ``lo``/``hi`` (scalar or per-entry arrays, inclusive, in the values' units) are optional
    bounds. Order of checks: type, shape, length, nonfinite, range.
    """
    try:
        arr = np.array(values, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ValidationError('type', f'{name}: not a sequence of numbers') from None
    if arr.ndim != 1:
        raise ValidationError('shape', f'{name}: expected a 1-D sequence, got shape {arr.shape}')
    if arr.size != expected_len:
        raise ValidationError('length', f'{name}: expected {expected_len} values, got {arr.size}')
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise ValidationError('nonfinite', f'{name}: non-finite values at indices {bad.tolist()}')
    low = np.zeros(arr.size, dtype=bool)
    high = np.zeros(arr.size, dtype=bool)
    if lo is not None:
        low = arr < np.asarray(lo, dtype=float)
    if hi is not None:
        high = arr > np.asarray(hi, dtype=float)
    bad = np.flatnonzero(low | high)
    if bad.size:
        i = int(bad[0])
        raise ValidationError('range', f'{name}: {bad.size} value(s) out of range, first at index '
                              f'{i} ({arr[i]:g}); indices {bad.tolist()}')
    return arr


def check_names(names: Sequence[str], expected_names: Sequence[str]) -> np.ndarray:
    """Index array ``idx`` with ``names[idx[k]] == expected_names[k]``, or raise ValidationError.

    Reorder a JointState with ``np.asarray(msg.position)[idx]``. The message must carry exactly
    the expected names, each once, in any order. Order of checks: type, duplicate, unknown,
    missing.
    """
    expected = list(expected_names)
    if len(set(expected)) != len(expected):
        raise ValueError('check_names: expected_names contains duplicates')
    try:
        got = list(names)
    except TypeError:
        raise ValidationError('type', 'names: not a sequence') from None
    if not all(isinstance(n, str) for n in got):
        raise ValidationError('type', 'names: all names must be strings')
    seen: dict[str, int] = {}
    dups = []
    for i, n in enumerate(got):
        if n in seen:
            dups.append(n)
        else:
            seen[n] = i
    if dups:
        raise ValidationError('duplicate', f'duplicate names: {sorted(set(dups))}')
    exp_set = set(expected)
    unknown = [n for n in got if n not in exp_set]
    if unknown:
        raise ValidationError('unknown', f'unknown names: {unknown}')
    missing = [n for n in expected if n not in seen]
    if missing:
        raise ValidationError('missing', f'missing names: {missing}')
    return np.array([seen[n] for n in expected], dtype=int)


class StampChecker:
    """Accept header stamps that are finite, newer than the last accepted one, not more than
    ``max_future_s`` ahead of ``now`` and not older than ``max_age_s``.

    ``check(stamp, now)`` returns the stamp (s) or raises ValidationError (``nonfinite``,
    ``future``, ``stale``, ``duplicate`` for a stamp equal to the last accepted one,
    ``out_of_order`` for an older one). Only accepted stamps advance the reference, so one
    rejected stamp never blocks later good ones; an accepted stamp up to ``max_future_s`` ahead
    can make the following ones out of order for at most that long.
    """

    def __init__(self, max_future_s: float, max_age_s: float) -> None:
        for nm, v in (('max_future_s', max_future_s), ('max_age_s', max_age_s)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f'{nm} must be finite and >= 0, got {v!r}')
        self.max_future_s = float(max_future_s)
        self.max_age_s = float(max_age_s)
        self._last: float | None = None

    def reset(self) -> None:
        self._last = None

    def check(self, stamp: float, now: float) -> float:
        try:
            s, t = float(stamp), float(now)
        except (TypeError, ValueError, OverflowError):
            raise ValidationError('nonfinite', 'stamp or clock is not a number') from None
        if not (math.isfinite(s) and math.isfinite(t)):
            raise ValidationError('nonfinite', f'non-finite stamp {s!r} or clock {t!r}')
        if s > t + self.max_future_s:
            raise ValidationError('future', f'stamp {s - t:.3f} s in the future '
                                  f'(max {self.max_future_s} s)')
        if t - s > self.max_age_s:
            raise ValidationError('stale', f'stamp {t - s:.3f} s old (max {self.max_age_s} s)')
        if self._last is not None:
            if s == self._last:
                raise ValidationError('duplicate', f'stamp {s:.6f} repeated')
            if s < self._last:
                raise ValidationError('out_of_order', f'stamp {self._last - s:.6f} s older than '
                                      'the last accepted one')
        self._last = s
        return s


class RateGuard:
    """Token bucket: ``allow(now)`` is True for at most ``burst`` messages at once and
    ``max_rate_hz`` on average; floods (e.g. 10x the expected rate) are cut to that rate.

    The bucket starts full. Time running backwards or non-finite refills nothing. ``dropped``
    counts refusals.
    """

    def __init__(self, max_rate_hz: float, burst: int) -> None:
        if not (isinstance(max_rate_hz, (int, float)) and math.isfinite(max_rate_hz)
                and max_rate_hz > 0):
            raise ValueError(f'max_rate_hz must be finite and > 0, got {max_rate_hz!r}')
        if int(burst) != burst or burst < 1:
            raise ValueError(f'burst must be an integer >= 1, got {burst!r}')
        self.max_rate_hz = float(max_rate_hz)
        self.burst = int(burst)
        self._tokens = float(self.burst)
        self._last: float | None = None
        self.dropped = 0
        self.allowed = 0

    def allow(self, now: float) -> bool:
        try:
            t = float(now)
        except (TypeError, ValueError, OverflowError):
            t = math.nan
        if math.isfinite(t):
            if self._last is not None and t > self._last:
                self._tokens = min(float(self.burst),
                                   self._tokens + (t - self._last) * self.max_rate_hz)
            if self._last is None or t > self._last:
                self._last = t
        if self._tokens >= 1.0:
            self._tokens -= 1.0
            self.allowed += 1
            return True
        self.dropped += 1
        return False


class ThrottledCounter:
    """Count dropped inputs by reason and say when to log about them.

    ``count(reason, now)`` increments the reason's counter and returns True when a log line
    should be written now: the first time a reason occurs and then at most once per
    ``period_s`` per reason. ``suppressed(reason)`` is the number counted since the last
    True for that reason (including the current one), for "N dropped since last log".
    """

    def __init__(self, period_s: float = 1.0) -> None:
        if not (isinstance(period_s, (int, float)) and math.isfinite(period_s) and period_s >= 0):
            raise ValueError(f'period_s must be finite and >= 0, got {period_s!r}')
        self.period_s = float(period_s)
        self.counts: dict[str, int] = {}
        self._last_log: dict[str, float] = {}
        self._since: dict[str, int] = {}

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def count(self, reason: str, now: float) -> bool:
        self.counts[reason] = self.counts.get(reason, 0) + 1
        self._since[reason] = self._since.get(reason, 0) + 1
        last = self._last_log.get(reason)
        try:
            t = float(now)
        except (TypeError, ValueError, OverflowError):
            t = math.nan
        if last is None or (math.isfinite(t) and (t - last >= self.period_s or t < last)):
            self._last_log[reason] = t if math.isfinite(t) else (last if last is not None else 0.0)
            return True
        return False

    def suppressed(self, reason: str) -> int:
        return self._since.get(reason, 0)

    def logged(self, reason: str) -> None:
        """Mark the reason's pending count as reported (call after writing the log line)."""
        self._since[reason] = 0

    def summary(self) -> str:
        """One line, e.g. ``'nonfinite=3 stale=1'`` (sorted by reason)."""
        return ' '.join(f'{k}={v}' for k, v in sorted(self.counts.items())) or 'none'
