"""The parameters a launch file hands one node: one merged params file under ``/**``.

launch_ros writes a ``parameters=[{...}]`` dict under ``/**``, and rcl lets a node's own
section (``replayer:`` in ``config/replayer.yaml``) win over ``/**`` whatever the order, so a
launch argument passed as a dict is silently ignored; a node's own section also does not
match the node once it is namespaced (``/arm1/replayer``). :func:`node_params_file` merges
the shipped files of one node (``/**`` and the node's section, in order) with the launch
overrides into one file whose only section is ``/**``: it applies to that node in any
namespace, and the overrides win. Nothing here needs ROS.
"""
from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any, Iterable, Mapping

import yaml

from bip_ros.params import load_params

__all__ = ['node_parameters', 'node_params_file']


def node_parameters(config_dir: str | Path, name: str, files: Iterable[str] = (),
                    overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """``config/muscles.yaml``, ``config/<f>.yaml`` for each of ``files``, then
    ``config/<name>.yaml`` (those that exist; the ``/**`` section and node ``name``'s), then
    ``overrides``: later values win."""
    config_dir = Path(config_dir)
    values: dict[str, Any] = {}
    for stem in ('muscles', *files, name):
        path = config_dir / f'{stem}.yaml'
        if path.is_file():
            values.update(load_params(path, name))
    values.update(overrides or {})
    return values


def node_params_file(config_dir: str | Path, name: str, files: Iterable[str] = (),
                     overrides: Mapping[str, Any] | None = None,
                     out_dir: str | Path | None = None) -> Path:
    """:func:`node_parameters` written as ``<out_dir>/<name>.yaml`` (a new temporary folder
    when ``out_dir`` is None) under ``/**``; returns its path."""
    out = Path(out_dir) if out_dir is not None else Path(tempfile.mkdtemp(prefix='bip_ros_'))
    out.mkdir(parents=True, exist_ok=True)
    path = out / f'{name}.yaml'
    doc = {'/**': {'ros__parameters': node_parameters(config_dir, name, files, overrides)}}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path
