"""Parameters with descriptors (description, range, read-only) and run-time validators."""
from __future__ import annotations

import math
import sys
from typing import Any, Callable

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.node import Node

from bip_ros.params import ConfigError, MuscleSet
from bip_ros.ros.runtime import StartupError


def declare(node: Node, name: str, default: Any, description: str, *,
            read_only: bool = False, lo: float | None = None, hi: float | None = None,
            step: float = 0.0) -> Any:
    """Declare a parameter with a descriptor (description, range, read-only); return its value.

    Ranges are enforced by rclpy for ints and floats (``lo``/``hi`` inclusive). A value given
    on the command line or in a params file that violates the range raises at declaration;
    :func:`run` turns that into a one-line error and exit code 2.
    """
    desc = ParameterDescriptor(description=description, read_only=read_only)
    if lo is not None or hi is not None:
        if isinstance(default, bool):
            pass
        elif isinstance(default, int):
            desc.integer_range = [IntegerRange(from_value=int(lo if lo is not None else -2**31),
                                               to_value=int(hi if hi is not None else 2**31 - 1),
                                               step=int(step))]
        elif isinstance(default, float):
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(lo if lo is not None else -sys.float_info.max),
                to_value=float(hi if hi is not None else sys.float_info.max), step=float(step))]
    try:
        return node.declare_parameter(name, default, desc).value
    except Exception as exc:  # noqa: BLE001 - rclpy raises several parameter exception types
        raise StartupError(f'parameter {name!r}: {exc}') from None


def reject_changes(node: Node, validators: dict[str, Callable[[Any], str | None]]) -> None:
    """Install a set-parameters callback: each validator returns None (ok) or a reason."""
    def callback(params) -> SetParametersResult:
        for p in params:
            check = validators.get(p.name)
            if check is None:
                continue
            reason = check(p.value)
            if reason:
                return SetParametersResult(successful=False, reason=f'{p.name}: {reason}')
        return SetParametersResult(successful=True)
    node.add_on_set_parameters_callback(callback)


def positive(value) -> str | None:
    if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        return f'must be a finite number > 0, got {value!r}'
    return None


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
