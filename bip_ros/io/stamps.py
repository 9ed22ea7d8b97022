"""Time stamps as numbers: float seconds, ``(sec, nanosec)`` pairs and integer nanoseconds.

The one home of stamp arithmetic (ROS-free: ``bip_ros.ros.convert`` builds the messages from
it, ``bip_ros.io.bags`` writes and reads bag stamps with it).

Convention (that of ``builtin_interfaces`` Time and Duration): ``t = sec + nanosec / 1e9``
with ``0 <= nanosec < 1e9`` and ``sec`` the floor of ``t``, so a negative time has a negative
``sec`` and a positive ``nanosec`` (-0.25 s is ``(-1, 750_000_000)``). Float seconds are
rounded to the nearest nanosecond (half to even) and the rounding carries into ``sec``:
1.9999999996 s is ``(2, 0)``. Non-finite seconds raise ``ValueError``.

Scalars use Python integers (unbounded: 1e300 s is a well-defined, huge integer; the message
builders check the int32 range of a message's ``sec``). The ``*_array`` forms are vectorised
over numpy arrays, give element for element what the scalar forms give, and use int64
nanoseconds: they raise ``ValueError`` for times beyond :data:`MAX_ARRAY_SEC` (about 292 years).
"""
from __future__ import annotations

import math

import numpy as np

NS_PER_S = 1_000_000_000
#: largest |t| (s) the int64 ``*_array`` forms accept
MAX_ARRAY_SEC = float((2**63 - 1) // NS_PER_S - 1)


def _finite(t) -> float:
    try:
        x = float(t)
    except (TypeError, ValueError):
        raise ValueError(f'time must be a number, got {t!r}') from None
    if not math.isfinite(x):
        raise ValueError(f'time must be finite, got {x!r}')
    return x


def sec_to_ns(t: float) -> int:
    """Float seconds -> integer nanoseconds (nearest, half to even)."""
    x = _finite(t)
    whole = math.floor(x)
    return whole * NS_PER_S + round((x - whole) * 1e9)   # x - whole is exact, in [0, 1)


def sec_to_parts(t: float) -> tuple[int, int]:
    """Float seconds -> ``(sec, nanosec)`` with ``0 <= nanosec < 1e9`` (carried)."""
    return ns_to_parts(sec_to_ns(t))


def ns_to_parts(ns: int) -> tuple[int, int]:
    """Integer nanoseconds -> ``(sec, nanosec)`` with ``0 <= nanosec < 1e9``."""
    sec, nsec = divmod(int(ns), NS_PER_S)
    return sec, nsec


def parts_to_ns(sec: int, nanosec: int) -> int:
    """``(sec, nanosec)`` -> integer nanoseconds (``nanosec`` may exceed 1e9: it is added)."""
    return int(sec) * NS_PER_S + int(nanosec)


def parts_to_sec(sec: int, nanosec: int) -> float:
    """``(sec, nanosec)`` -> float seconds."""
    return int(sec) + int(nanosec) / 1e9


def ns_to_sec(ns: int, origin_ns: int = 0) -> float:
    """Integer nanoseconds (since ``origin_ns``) -> float seconds."""
    return float(int(ns) - int(origin_ns)) / 1e9


# ------------------------------------------------------------------------------ vectorised
def _finite_array(t) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(t, dtype=np.float64)
    if not np.all(np.isfinite(x)):
        raise ValueError('times must be finite')
    if x.size and float(np.max(np.abs(x))) > MAX_ARRAY_SEC:
        raise ValueError(f'times beyond +-{MAX_ARRAY_SEC:.0f} s do not fit int64 nanoseconds')
    whole = np.floor(x)
    return whole, np.round((x - whole) * 1e9).astype(np.int64)


def sec_to_ns_array(t) -> np.ndarray:
    """Float seconds (array) -> int64 nanoseconds, element for element as :func:`sec_to_ns`."""
    whole, frac_ns = _finite_array(t)
    return whole.astype(np.int64) * NS_PER_S + frac_ns


def sec_to_parts_array(t) -> tuple[np.ndarray, np.ndarray]:
    """Float seconds (array) -> int64 ``(sec, nanosec)`` arrays, as :func:`sec_to_parts`."""
    whole, frac_ns = _finite_array(t)
    carry = frac_ns >= NS_PER_S
    return whole.astype(np.int64) + carry, frac_ns - carry * np.int64(NS_PER_S)


def parts_to_sec_array(sec, nanosec) -> np.ndarray:
    """``(sec, nanosec)`` arrays -> float64 seconds, as :func:`parts_to_sec`."""
    return (np.asarray(sec, dtype=np.int64).astype(np.float64)
            + np.asarray(nanosec, dtype=np.int64) / 1e9)


def ns_to_sec_array(ns, origin_ns: int = 0) -> np.ndarray:
    """int64 nanoseconds (since ``origin_ns``) -> float64 seconds, as :func:`ns_to_sec`."""
    return (np.asarray(ns, dtype=np.int64) - np.int64(origin_ns)).astype(np.float64) / 1e9
