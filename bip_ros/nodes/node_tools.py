"""Helpers shared by the driver-side nodes (pam_driver, sim_plant, smoother, tracker_bridge).

Kept apart from :mod:`bip_ros.nodes.common` so both can grow independently:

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



def run(make_node, args=None) -> int:
    """The entry-point shape of :func:`bip_ros.nodes.common.run` (exit codes 0 / 2), for
    nodes that must still publish while shutting down (pam_driver ramps to safe in close()).

    rclpy's own signal handler would invalidate the context on SIGINT before ``close()`` runs;
    here SIGINT and SIGTERM raise KeyboardInterrupt in the spinning thread instead, so
    ``close()`` runs with a live context, then the node is destroyed and rclpy shut down.
    Also a one-line error and exit 2 when rcl refuses the command line (unparseable
    ``--params-file``).
    """
    import signal
    import sys

    import rclpy
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:
        line = str(exc).splitlines()[0] if str(exc) else 'rcl initialisation failed'
        print(f'[ERROR] {line}', file=sys.stderr)
        return 2

    def _interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            previous[sig] = signal.signal(sig, _interrupt)
        except ValueError:          # not the main thread (tests): keep the defaults
            pass
    node = None
    code = 0
    try:
        node = make_node()
        rclpy.spin(node)
    except StartupError as exc:
        print(f'[ERROR] {exc}', file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for sig in previous:        # a second Ctrl-C during close() must not abort it
            signal.signal(sig, signal.SIG_IGN)
        if node is not None:
            close = getattr(node, 'close', None)
            if callable(close):
                try:
                    close()
                except Exception as exc:  # noqa: BLE001 - still shut down
                    print(f'[WARN] close failed: {exc}', file=sys.stderr)
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return code
