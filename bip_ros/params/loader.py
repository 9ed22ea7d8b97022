"""Read the package's ROS 2 parameter files without ROS.

The files under ``config/`` are ordinary ROS 2 parameter files::

    /**:                       # wildcard section, applies to every node
      ros__parameters: {...}
    pam_driver:                # a node's own section (``/pam_driver`` is accepted too)
      ros__parameters: {...}

``load_params`` merges the wildcard section with the node's own section (the node's values
win), the way ``--params-file`` does on a ROS install, so the core and the nodes read the
same numbers.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from bip_ros import paths

__all__ = ['ConfigError', 'load_params', 'read_param_file', 'section_node', 'MuscleSet']


class ConfigError(ValueError):
    """A parameter file is missing, unreadable or holds an invalid value (one-line message)."""


def _section(doc: dict, key: str, path: Path) -> dict:
    sec = doc.get(key)
    if sec is None:
        return {}
    if (not isinstance(sec, dict) or set(sec) - {'ros__parameters'}
            or not isinstance(sec.get('ros__parameters') or {}, dict)):
        raise ConfigError(f'{path}: section {key!r} must hold a ros__parameters mapping')
    return dict(sec.get('ros__parameters') or {})


def read_param_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Every section of the ROS 2 parameter file ``path``: section key -> ros__parameters.

    Raises ``ConfigError`` naming the file when it cannot be read, is not YAML or a section
    is not a ``ros__parameters`` mapping.
    """
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ConfigError(f'{path}: cannot read parameter file ({exc.strerror or exc})') from None
    except yaml.YAMLError as exc:
        first = str(exc).splitlines()[0] if str(exc) else 'syntax error'
        raise ConfigError(f'{path}: not valid YAML ({first})') from None
    if not isinstance(doc, dict):
        raise ConfigError(f'{path}: expected a mapping of node names to ros__parameters')
    return {str(key): _section(doc, key, path) for key in doc}


def section_node(key: str) -> str:
    """The node name a section key applies to (``/ns/pam_driver`` -> ``pam_driver``)."""
    return str(key).strip('/').split('/')[-1]


def load_params(path: str | Path, node_name: str | None = None) -> dict[str, Any]:
    """Parameters of ``node_name`` in the ROS 2 parameter file ``path``.

    Returns the ``/**`` section merged with the node's section (``node_name`` or
    ``/node_name``; a namespaced ``/ns/node_name`` key also matches its last component).
    With ``node_name=None`` only ``/**`` is returned, or, when the file has exactly one
    section, that section. Raises ``ConfigError`` naming the file when it cannot be read.
    """
    sections = read_param_file(path)
    params = dict(sections.get('/**', {}))
    if node_name is None:
        if not params and len(sections) == 1:
            params = dict(next(iter(sections.values())))
        return params
    name = node_name.strip('/')
    for key, values in sections.items():
        if key == '/**':
            continue
        if key.strip('/') == name or section_node(key) == name:
            params.update(values)
    return params


def _float_array(params: dict, field: str, path: Path) -> np.ndarray:
    if field not in params:
        raise ConfigError(f'{path}: missing field {field!r}')
    raw = params[field]
    if not isinstance(raw, (list, tuple)):
        raise ConfigError(f'{path}: field {field!r} must be a list of numbers, one per muscle')
    try:
        arr = np.asarray(raw, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f'{path}: field {field!r} holds a value that is not a number') from None
    if arr.ndim != 1:
        raise ConfigError(f'{path}: field {field!r} must be a flat list')
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f'{path}: field {field!r} holds a non-finite value')
    return arr


@dataclass(frozen=True)
class MuscleSet:
    """The robot's muscles: names and per-muscle pressure limits (gauge Pa) and rate limits.

    All arrays have one entry per muscle, in the order of ``names``.
    """

    names: tuple[str, ...]
    min_pa: np.ndarray
    max_pa: np.ndarray
    rest_pa: np.ndarray
    max_rate_pa_s: np.ndarray

    @property
    def n(self) -> int:
        return len(self.names)

    @classmethod
    def from_params(cls, params: dict, path: str | Path = '<params>') -> 'MuscleSet':
        """Build and validate from a parameter dict (``path`` only names the source)."""
        path = Path(path)
        names = params.get('muscle_names')
        if names is None:
            raise ConfigError(f'{path}: missing field \'muscle_names\'')
        if (not isinstance(names, (list, tuple)) or not names
                or not all(isinstance(n, str) and n for n in names)):
            raise ConfigError(f'{path}: field \'muscle_names\' must be a non-empty list of names')
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise ConfigError(f'{path}: field \'muscle_names\' has duplicates: {", ".join(dup)}')
        arrays = {}
        for field in ('min_pressure_pa', 'max_pressure_pa', 'rest_pressure_pa',
                      'max_rate_pa_per_s'):
            arr = _float_array(params, field, path)
            if arr.shape[0] != len(names):
                raise ConfigError(f'{path}: field {field!r} has {arr.shape[0]} entries, '
                                  f'expected {len(names)} (one per muscle)')
            arrays[field] = arr
        lo, hi, rest = (arrays['min_pressure_pa'], arrays['max_pressure_pa'],
                        arrays['rest_pressure_pa'])
        for field, bad in (('max_pressure_pa', hi < lo),
                           ('rest_pressure_pa', (rest < lo) | (rest > hi)),
                           ('max_rate_pa_per_s', arrays['max_rate_pa_per_s'] <= 0)):
            if np.any(bad):
                which = ', '.join(names[i] for i in np.flatnonzero(bad)[:3])
                rule = {'max_pressure_pa': 'must be >= min_pressure_pa',
                        'rest_pressure_pa': 'must lie within [min_pressure_pa, max_pressure_pa]',
                        'max_rate_pa_per_s': 'must be > 0'}[field]
                raise ConfigError(f'{path}: field {field!r} {rule} (muscle {which})')
        for arr in arrays.values():
            arr.setflags(write=False)
        return cls(tuple(names), lo, hi, rest, arrays['max_rate_pa_per_s'])

    @classmethod
    def load(cls, path: str | Path | None = None, node_name: str | None = None) -> 'MuscleSet':
        """Load ``config/muscles.yaml`` (or ``path``); raises ``ConfigError`` on bad content."""
        path = Path(path) if path is not None else paths.config_path('muscles')
        return cls.from_params(load_params(path, node_name), path)
