"""Input handling shared by every subscription: drop counting and JointState validation."""
from __future__ import annotations

import threading

import numpy as np
from rclpy.node import Node

from bip_ros.control.validation import ThrottledCounter, ValidationError, check_names, check_vector
from bip_ros.params import MuscleSet


class DropLog:
    """Per-(topic, reason) drop counts with one throttled warning per reason and period."""

    def __init__(self, node: Node, period_s: float = 2.0) -> None:
        self._node = node
        self._counter = ThrottledCounter(period_s)
        self._lock = threading.Lock()

    def drop(self, topic: str, reason: str, message: str, now: float) -> None:
        key = f'{topic}:{reason}'
        with self._lock:
            log = self._counter.count(key, now)
            n = self._counter.suppressed(key)
            if log:
                self._counter.logged(key)
        if log:
            self._node.get_logger().warning(
                f'dropped {topic} ({reason}): {message}' + (f' [{n} since last report]'
                                                            if n > 1 else ''))

    @property
    def counts(self) -> dict[str, int]:
        with self._lock:
            return dict(self._counter.counts)

    @property
    def total(self) -> int:
        with self._lock:
            return self._counter.total

    def values(self, prefix: str = 'drops ') -> dict[str, int]:
        out = {f'{prefix}{k}': v for k, v in sorted(self.counts.items())}
        out[f'{prefix}total'] = self.total
        return out


def joint_values(names, values, muscles: MuscleSet, what: str, lo=None, hi=None) -> np.ndarray:
    """Values of a JointState-like message in muscle order; raises ValidationError.

    Checks, in order: one value per name (``length``), names (``type``/``duplicate``/
    ``unknown``/``missing``), finite numbers (``nonfinite``), ``lo <= v <= hi`` (``range``).
    """
    try:
        vals = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError, OverflowError):
        raise ValidationError('type', f'{what}: positions are not numbers') from None
    if vals.size != len(names):
        raise ValidationError('length', f'{what}: {len(names)} names but {vals.size} positions')
    idx = check_names(names, muscles.names)
    return check_vector(vals[idx], muscles.n, what, lo=lo, hi=hi)
