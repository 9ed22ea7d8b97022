"""Resampling: several streams, each with its own stamps, onto one time base by linear
interpolation over their common overlap (demonstration bags and recordings)."""
from __future__ import annotations

import math

import numpy as np

__all__ = ['ResampleError', 'resample']


class ResampleError(ValueError):
    """Streams that cannot be resampled (none, a bad rate, too few stamps, no overlap)."""


def _clean(t: np.ndarray, values: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray]:
    """Sort by time and drop repeated stamps (the first sample of a stamp is kept)."""
    t = np.asarray(t, dtype=float)
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        values = values[:, None]
    if t.ndim != 1 or values.shape[0] != t.shape[0]:
        raise ResampleError(f'stream {what}: times {t.shape} and values {values.shape} '
                            f'do not match')
    finite = np.isfinite(t) & np.all(np.isfinite(values), axis=1)
    t, values = t[finite], values[finite]
    order = np.argsort(t, kind='stable')
    t, values = t[order], values[order]
    keep = np.ones(len(t), dtype=bool)
    keep[1:] = np.diff(t) > 0
    return t[keep], values[keep]


def resample(streams: dict, rate_hz: float, reference: str | None = None
             ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Linearly interpolate every stream onto one time base over their common overlap.

    ``streams`` maps names to ``(t, values[, names])``. The base steps ``1 / rate_hz`` from the
    first instant every stream covers, anchored on ``reference``'s own stamps when given (so at
    that stream's rate its samples are reproduced), up to the last instant every stream covers.
    Stamps are sorted and duplicates dropped first; non-finite samples are dropped.

    Returns ``(t (T,), {name: (T, d)})``.

    Raises:
        ResampleError: no streams, a bad rate, a stream with fewer than 2 distinct stamps, or no
        overlap of at least one sample.
    """
    if not streams:
        raise ResampleError('resample: no streams')
    rate_hz = float(rate_hz)
    if not math.isfinite(rate_hz) or rate_hz <= 0:
        raise ResampleError(f'resample: rate must be a positive number of Hz, got {rate_hz}')
    if reference is not None and reference not in streams:
        raise ResampleError(f'resample: reference stream {reference} not among the streams')
    clean = {}
    for name, stream in streams.items():
        t, values = _clean(stream[0], stream[1], name)
        if len(t) < 2:
            raise ResampleError(f'resample: stream {name} has fewer than 2 distinct stamps')
        clean[name] = (t, values)
    lo = max(t[0] for t, _ in clean.values())
    hi = min(t[-1] for t, _ in clean.values())
    if hi < lo:
        raise ResampleError(f'resample: streams do not overlap in time ({lo:.3f} s > {hi:.3f} s)')
    step = 1.0 / rate_hz
    anchor = clean[reference][0][0] if reference is not None else lo
    eps = 1e-9 * rate_hz  # a nanosecond, in samples
    k0 = math.ceil((lo - anchor) * rate_hz - eps)
    k1 = math.floor((hi - anchor) * rate_hz + eps)
    if k1 < k0:
        raise ResampleError('resample: the streams overlap for less than one sample')
    base = anchor + np.arange(k0, k1 + 1) * step
    base = np.clip(base, lo, hi)
    out = {}
    for name, (t, values) in clean.items():
        out[name] = np.column_stack([np.interp(base, t, values[:, j])
                                     for j in range(values.shape[1])])
    return base, out
