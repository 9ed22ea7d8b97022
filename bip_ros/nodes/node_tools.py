"""Helpers shared by the driver-side nodes (pam_driver, sim_plant, smoother, tracker_bridge).

Kept apart from :mod:`bip_ros.nodes.common` (which has the entry-point ``run``):

- :func:`declare_muscles`: the muscle set as read-only parameters (defaults from
  ``config/muscles.yaml``; ``--params-file config/muscles.yaml`` overrides), validated by
  :class:`bip_ros.config.MuscleSet`; a bad set is a :class:`StartupError`.
- :class:`DropLog`: count dropped inputs per topic and reason, log one throttled warning per
  reason (``ThrottledCounter``), expose the counts for ``/diagnostics``.
- :func:`joint_values`: validate a JointState-like ``(names, values)`` against the muscle set
  (names, lengths, NaN/inf, range) and return the values in muscle order.
"""
from __future__ import annotations

import math
import threading
from typing import Any, Callable

import numpy as np
from rclpy.node import Node

from bip_ros.config import ConfigError, MuscleSet
from bip_ros.control.validation import ThrottledCounter, ValidationError, check_names, check_vector
from bip_ros.nodes.common import StartupError, declare

MUSCLE_FIELDS = ('min_pressure_pa', 'max_pressure_pa', 'rest_pressure_pa', 'max_rate_pa_per_s')


def declare_muscles(node: Node) -> MuscleSet:
    """Declare ``muscle_names`` and the per-muscle limits read-only; return the validated set."""
    try:
        default = MuscleSet.load()
    except (ConfigError, FileNotFoundError) as exc:
        raise StartupError(f'muscle set: {exc}') from None
    params: dict[str, Any] = {
        'muscle_names': declare(node, 'muscle_names', list(default.names),
                                'Muscle names, the order of every per-muscle list', read_only=True)}
    for field, arr in zip(MUSCLE_FIELDS, (default.min_pa, default.max_pa, default.rest_pa,
                                          default.max_rate_pa_s)):
        params[field] = list(declare(node, field, [float(v) for v in arr],
                                     f'Per-muscle {field} (config/muscles.yaml)', read_only=True))
    try:
        return MuscleSet.from_params(params, '<parameters>')
    except ConfigError as exc:
        raise StartupError(f'muscle set: {exc}') from None


def choice(options: tuple[str, ...]) -> Callable[[Any], str | None]:
    def check(value) -> str | None:
        if value not in options:
            return f'must be one of {", ".join(options)}; got {value!r}'
        return None
    return check


def finite_at_least(lo: float, strict: bool = False) -> Callable[[Any], str | None]:
    def check(value) -> str | None:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and \
            math.isfinite(value) and (value > lo if strict else value >= lo)
        if not ok:
            return f'must be a finite number {">" if strict else ">="} {lo:g}, got {value!r}'
        return None
    return check


def require(cond: bool, message: str) -> None:
    """Raise :class:`StartupError` with ``message`` unless ``cond``."""
    if not cond:
        raise StartupError(message)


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
