"""Parameter files checked against the node specs, and the ROS-free way to read a node's values.

:func:`check_file` refuses, with one line naming the file, the node and the key, a section
for a node that has no spec, a key the node does not declare, a value of the wrong type
(``kp: abc``, ``kp: "2.0"``, ``kp: 2`` for a float) or out of range. :func:`load_node` is what
the in-process simulator uses instead of reading YAML itself: the spec's defaults, overridden
by the node's shipped files (``config/<node>.yaml``; ``sim_plant`` also ``config/plant.yaml``)
or a given file, every value checked.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable

from bip_ros import paths
from bip_ros.params.loader import ConfigError, read_param_file, section_node
from bip_ros.params.nodes import NODES, node_spec
from bip_ros.params.spec import NodeSpec, validate

__all__ = ['SHIPPED_FILES', 'shipped_files', 'check_section', 'check_file', 'load_node']

#: parameters every rclpy node declares itself (not in the specs), with their type
ROS_BUILTIN: dict[str, type] = {'use_sim_time': bool}

#: config/ files a node is started with, besides config/muscles.yaml, in order
SHIPPED_FILES: dict[str, tuple[str, ...]] = {'sim_plant': ('plant', 'sim_plant')}


def shipped_files(node: str) -> list[Path]:
    """The node's own shipped parameter files (those that exist), ``config/muscles.yaml`` not
    included."""
    names = SHIPPED_FILES.get(node, (node,))
    return [p for p in (paths.config_path(n) for n in names) if p.is_file()]


def _n_muscles(values: dict[str, Any]) -> int | None:
    names = values.get('muscle_names')
    return len(names) if isinstance(names, (list, tuple)) else None


def check_section(spec: NodeSpec, values: dict[str, Any], where: str = '<params>') -> dict:
    """``values`` if every key is declared by ``spec`` with a valid value, else ``ConfigError``
    (``<where>: <node>: parameter '<key>': <reason>``)."""
    n = _n_muscles(values)
    for key, value in values.items():
        if key in ROS_BUILTIN and isinstance(value, ROS_BUILTIN[key]):
            continue
        if key not in spec:
            raise ConfigError(f'{where}: {spec.node}: parameter {key!r} is not declared by '
                              f'{spec.node}')
        reason = validate(spec[key], value, n)
        if reason:
            raise ConfigError(f'{where}: {spec.node}: parameter {key!r}: {reason}')
    return values


def _check_wildcard(values: dict[str, Any], where: str) -> None:
    """A ``/**`` key must be declared by some node, with a value valid for one of them."""
    n = _n_muscles(values)
    for key, value in values.items():
        if key in ROS_BUILTIN and isinstance(value, ROS_BUILTIN[key]):
            continue
        specs = [s for s in NODES.values() if key in s]
        if not specs:
            raise ConfigError(f'{where}: /**: parameter {key!r} is not declared by any node')
        reasons = [validate(s[key], value, n) for s in specs]
        if all(reasons):        # valid for none of the nodes that declare it
            raise ConfigError(f'{where}: /** ({specs[0].node}): parameter {key!r}: '
                              f'{reasons[0]}')


def check_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Check the parameter file ``path`` against the specs; return its sections.

    Raises ``ConfigError`` (one line naming the file, node and key) on a section for an
    unknown node, an undeclared key, a wrong type or a value out of range.
    """
    sections = read_param_file(path)
    for key, values in sections.items():
        if key == '/**':
            _check_wildcard(values, str(path))
            continue
        node = section_node(key)
        if node not in NODES:
            raise ConfigError(f'{path}: section {key!r}: no node {node!r} (known: '
                              f'{", ".join(NODES)})')
        check_section(NODES[node], values, str(path))
    return sections


def _node_values(sections: dict[str, dict], node: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, values in sections.items():
        if key != '/**' and section_node(key) == node:
            out.update(values)
    return out


def load_node(node: str, files: str | Path | Iterable[str | Path] | None = None,
              **overrides: Any) -> dict[str, Any]:
    """The parameters of ``node`` without ROS: spec defaults < ``files`` < ``overrides``.

    ``files`` defaults to the node's shipped files (:func:`shipped_files`); each is checked
    with :func:`check_file` and its section for ``node`` applied. ``overrides`` are
    validated too. The per-muscle lists are not included (``MuscleSet.load``). Raises
    ``ConfigError`` (one line) on any bad value; ``KeyError`` for a node without a spec.
    """
    spec = node_spec(node)
    if files is None:
        files = shipped_files(spec.node)
    elif isinstance(files, (str, Path)):
        files = [files]
    values = spec.defaults()
    for path in files:
        values.update(_node_values(check_file(path), spec.node))
    values.update(check_section(spec, dict(overrides), '<overrides>'))
    return values
