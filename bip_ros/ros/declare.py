"""Declare a node's parameters from its spec (``bip_ros.params``) and guard run-time changes.

:func:`declare_params` is the one place a node's parameters meet ROS: it declares every
parameter of the node's :class:`~bip_ros.params.NodeSpec` with a descriptor (description and
unit, integer or floating-point range, read-only flag, choices and list length), checks the
start-up values with the spec's :func:`~bip_ros.params.validate` (a bad one is a
:class:`StartupError`: one line, exit code 2), and installs one set-parameters callback that
refuses read-only and invalid values with the spec's reason. After an accepted change the
returned dict is updated in place and the node's ``apply`` hook gets the changed values.
"""
from __future__ import annotations

import sys
from typing import Any, Callable

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.node import Node

from bip_ros.params import ConfigError, MuscleSet, NodeSpec, ParamSpec, validate
from bip_ros.params.nodes.muscles import MUSCLE_FIELDS
from bip_ros.params.spec import MUSCLES
from bip_ros.ros.runtime import StartupError

__all__ = ['descriptor', 'declare_params', 'muscle_set']

_INT_MIN, _INT_MAX = -2**63, 2**63 - 1

ApplyHook = Callable[[dict[str, Any]], None]
#: a check across parameters: all values (after a change) -> None or the reason
CrossCheck = Callable[[dict[str, Any]], 'str | None']


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ROS descriptor of one parameter (ranges only for scalar ints and floats)."""
    text = spec.description + (f' [{spec.unit}]' if spec.unit else '')
    limits = []
    if spec.choices:
        limits.append('one of ' + ', '.join(map(str, spec.choices)))
    if spec.length is not None:
        limits.append('one entry per muscle' if spec.length == MUSCLES
                      else f'{spec.length} entries')
    if spec.is_list and (spec.lo is not None or spec.hi is not None):
        limits.append(f'each in [{spec.lo if spec.lo is not None else "-inf"}, '
                      f'{spec.hi if spec.hi is not None else "inf"}]')
    desc = ParameterDescriptor(description=text, read_only=spec.read_only,
                               additional_constraints='; '.join(limits))
    if spec.lo is None and spec.hi is None:
        return desc
    if spec.type == 'int':
        desc.integer_range = [IntegerRange(
            from_value=int(spec.lo) if spec.lo is not None else _INT_MIN,
            to_value=int(spec.hi) if spec.hi is not None else _INT_MAX, step=0)]
    elif spec.type == 'float':
        desc.floating_point_range = [FloatingPointRange(
            from_value=float(spec.lo) if spec.lo is not None else -sys.float_info.max,
            to_value=float(spec.hi) if spec.hi is not None else sys.float_info.max, step=0.0)]
    return desc


def _plain(value: Any) -> Any:
    """rclpy hands arrays back as array.array / lists: make them plain lists."""
    if isinstance(value, (str, bytes, bool, int, float)) or value is None:
        return value
    try:
        return list(value)
    except TypeError:
        return value


def _muscle_defaults() -> dict[str, Any]:
    try:
        ms = MuscleSet.load()
    except (ConfigError, FileNotFoundError) as exc:
        raise StartupError(f'muscle set: {exc}') from None
    arrays = (ms.min_pa, ms.max_pa, ms.rest_pa, ms.max_rate_pa_s)
    return {'muscle_names': list(ms.names),
            **{f: [float(v) for v in a] for f, a in zip(MUSCLE_FIELDS, arrays)}}


def _declare_all(node: Node, spec: NodeSpec) -> dict[str, Any]:
    defaults = _muscle_defaults() if any(p.default is None for p in spec) else {}
    values: dict[str, Any] = {}
    for p in spec:
        default = p.python_default() if p.default is not None else defaults[p.name]
        try:
            values[p.name] = _plain(node.declare_parameter(p.name, default,
                                                           descriptor(p)).value)
        except Exception as exc:  # noqa: BLE001 - rclpy raises several parameter exceptions
            raise StartupError(f'parameter {p.name!r}: {exc}') from None
    return values


def declare_params(node: Node, spec: NodeSpec, apply: ApplyHook | None = None,
                   check: CrossCheck | None = None) -> dict[str, Any]:
    """Declare every parameter of ``spec`` on ``node``; return name -> value.

    Start-up values (defaults, params files, ``-p``) that the spec (or ``check``, a rule
    across parameters, given all values) refuses raise :class:`StartupError` naming the
    parameter. At run time, read-only parameters and values the spec or ``check`` refuses
    are rejected with the reason; accepted values update the returned dict, then
    ``apply(changed)`` is called with the changed parameters that are ``dynamic``.
    """
    values = _declare_all(node, spec)
    n = len(values['muscle_names']) if 'muscle_names' in values else None
    for p in spec:
        reason = validate(p, values[p.name], n)
        if reason:
            raise StartupError(f'parameter {p.name!r}: {reason}')
    reason = check(values) if check is not None else None
    if reason:
        raise StartupError(reason)

    def on_set(params) -> SetParametersResult:
        new = {}
        for prm in params:
            if prm.name not in spec:
                continue
            p = spec[prm.name]
            if p.read_only:
                return SetParametersResult(successful=False,
                                           reason=f'{prm.name}: read-only parameter')
            new[prm.name] = _plain(prm.value)
            reason = validate(p, new[prm.name], n)
            if reason:
                return SetParametersResult(successful=False, reason=f'{prm.name}: {reason}')
        reason = check({**values, **new}) if check is not None and new else None
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def post_set(params) -> None:
        changed = {prm.name: _plain(prm.value) for prm in params if prm.name in spec}
        values.update(changed)
        dynamic = {k: v for k, v in changed.items() if spec[k].dynamic}
        if apply is not None and dynamic:
            apply(dynamic)

    node.add_on_set_parameters_callback(on_set)
    node.add_post_set_parameters_callback(post_set)
    return values


def muscle_set(values: dict[str, Any]) -> MuscleSet:
    """The validated muscle set among declared values (StartupError with one line if bad)."""
    try:
        return MuscleSet.from_params(values, '<parameters>')
    except ConfigError as exc:
        raise StartupError(f'muscle set: {exc}') from None
