"""Parameter specifications: one frozen :class:`ParamSpec` per parameter, one :class:`NodeSpec`
per node, and :func:`validate`, the one check every reader of a value uses (the ROS
declaration and set-parameters callback, the parameter-file checker, the ROS-free loaders).

Types follow ROS 2 parameter types: ``bool``, ``int``, ``float``, ``str``, ``float[]``,
``str[]``. As in rclpy, a value's type must match exactly: an integer is not accepted for a
``float`` parameter (rclpy refuses ``kp: 2`` for a double ``kp`` at start-up; write ``2.0``)
and ``True`` is not an ``int``. Ranges (``lo``/``hi``) are inclusive and apply to every
element of a list.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterator

__all__ = ['TYPES', 'MUSCLES', 'ParamSpec', 'NodeSpec', 'validate', 'type_name']

#: the parameter types (ROS 2: BOOL, INTEGER, DOUBLE, STRING, DOUBLE_ARRAY, STRING_ARRAY)
TYPES = ('bool', 'int', 'float', 'str', 'float[]', 'str[]')
#: ``ParamSpec.length`` for lists with one entry per muscle (config/muscles.yaml)
MUSCLES = 'muscles'

_SCALAR = {'bool': bool, 'int': int, 'float': float, 'str': str}


@dataclass(frozen=True)
class ParamSpec:
    """One parameter of one node: its type, default and what values it accepts.

    ``default`` is the shipped value. Only the per-muscle lists (``length == MUSCLES``) have
    ``default=None``: their values are the robot description ``config/muscles.yaml``.
    ``read_only``: fixed after start-up. ``dynamic``: changeable at run time and applied by
    the node's apply hook. Neither: accepted at run time, used from the next (re)configure
    or restart (see the node's documentation).
    """

    name: str
    type: str
    default: Any
    description: str
    unit: str = ''
    lo: float | None = None
    hi: float | None = None
    choices: tuple = ()
    length: int | str | None = None
    read_only: bool = False
    dynamic: bool = False

    def __post_init__(self) -> None:
        if self.type not in TYPES:
            raise ValueError(f'{self.name}: type must be one of {", ".join(TYPES)}')
        if self.read_only and self.dynamic:
            raise ValueError(f'{self.name}: a read-only parameter cannot be dynamic')
        if isinstance(self.default, list):
            object.__setattr__(self, 'default', tuple(self.default))
        if self.default is None:
            if self.length != MUSCLES:
                raise ValueError(f'{self.name}: only per-muscle lists may have no default')
            return
        reason = validate(self, self.default)
        if reason:
            raise ValueError(f'{self.name}: default {self.default!r}: {reason}')

    @property
    def is_list(self) -> bool:
        return self.type.endswith('[]')

    @property
    def element_type(self) -> str:
        return self.type[:-2] if self.is_list else self.type

    def python_default(self) -> Any:
        """The default as rclpy wants it (lists as lists)."""
        return list(self.default) if self.is_list and self.default is not None else self.default


def type_name(value: Any) -> str:
    """The spec type name of a value as it would reach a node (for error messages)."""
    if isinstance(value, bool):
        return 'bool'
    for name, cls in (('int', int), ('float', float), ('str', str)):
        if isinstance(value, cls):
            return name
    if isinstance(value, (list, tuple)):
        kinds = sorted({type_name(v) for v in value})
        return f'{kinds[0]}[]' if len(kinds) == 1 else 'mixed list'
    return type(value).__name__


def _scalar_reason(spec: ParamSpec, value: Any, etype: str) -> str | None:
    cls = _SCALAR[etype]
    if isinstance(value, bool) and etype != 'bool':
        return f'expected {etype}, got bool {value!r}'
    if not isinstance(value, cls):
        hint = ' (write it with a decimal point)' if etype == 'float' and \
            isinstance(value, int) else ''
        return f'expected {etype}, got {type_name(value)} {value!r}{hint}'
    if etype == 'float' and not math.isfinite(value):
        return f'must be finite, got {value!r}'
    if spec.lo is not None and value < spec.lo:
        return f'must be >= {spec.lo:g}, got {value!r}'
    if spec.hi is not None and value > spec.hi:
        return f'must be <= {spec.hi:g}, got {value!r}'
    if spec.choices and value not in spec.choices:
        return f'must be one of {", ".join(map(str, spec.choices))}; got {value!r}'
    return None


def validate(spec: ParamSpec, value: Any, n_muscles: int | None = None) -> str | None:
    """``None`` when ``value`` is acceptable for ``spec``, else the reason (one line).

    Checks the type (exactly, as ROS does), finiteness of floats, the inclusive range and
    the choices (per element for lists) and the list length (``MUSCLES``: ``n_muscles``
    entries, checked only when ``n_muscles`` is given).
    """
    if not spec.is_list:
        return _scalar_reason(spec, value, spec.type)
    if not isinstance(value, (list, tuple)):
        return f'expected a list ({spec.type}), got {type_name(value)} {value!r}'
    if not value:
        return 'must not be empty'
    for i, item in enumerate(value):
        reason = _scalar_reason(spec, item, spec.element_type)
        if reason:
            return f'entry {i}: {reason}'
    want = n_muscles if spec.length == MUSCLES else spec.length
    if want is not None and len(value) != want:
        what = ' (one per muscle)' if spec.length == MUSCLES else ''
        return f'must have {want} entries{what}, got {len(value)}'
    return None


@dataclass(frozen=True)
class NodeSpec:
    """Every parameter of one node, in declaration order."""

    node: str
    params: tuple[ParamSpec, ...]
    summary: str = ''
    lifecycle: bool = False

    def __post_init__(self) -> None:
        names = [p.name for p in self.params]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f'{self.node}: parameters declared twice: {", ".join(dup)}')

    def __iter__(self) -> Iterator[ParamSpec]:
        return iter(self.params)

    def __contains__(self, name: object) -> bool:
        return any(p.name == name for p in self.params)

    def __getitem__(self, name: str) -> ParamSpec:
        for p in self.params:
            if p.name == name:
                return p
        raise KeyError(f'{self.node} declares no parameter {name!r}')

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    def defaults(self) -> dict[str, Any]:
        """Name -> default for every parameter that has one (not the per-muscle lists)."""
        return {p.name: p.python_default() for p in self.params if p.default is not None}
