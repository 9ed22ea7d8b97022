"""The monitor's recorded streams of one graph run as an ``.npz`` file, and back.

``bench/lag_graph.py`` keeps every run's streams (published trajectories, ``/pam/reference``,
``/pam/state``, ``/bip/active``) so the residual between prediction and measured pressure can
be split into its parts offline (:mod:`bip_ros.graph.lag_parts`) without re-running the graph.
ROS-free.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ['RunStreams', 'save_streams', 'load_streams']


@dataclass
class RunStreams:
    """One run: trajectories (receive time, stamp, times, values), reference and state
    (receive time, stamp, values), /bip/active (receive time, value), muscle names."""

    traj_rx: np.ndarray
    traj_t: np.ndarray
    traj_times: list
    traj_values: list
    ref_rx: np.ndarray
    ref_t: np.ndarray
    ref: np.ndarray
    state_rx: np.ndarray
    state_t: np.ndarray
    state: np.ndarray
    active_rx: np.ndarray
    active: np.ndarray
    names: list


def save_streams(mon, path: Path) -> Path:
    """Write the monitor's streams (a :class:`~bip_ros.graph.monitor.Monitor`) to ``path``."""
    with mon.lock:
        arrays = {
            'traj_rx': np.asarray(mon.traj.rx, float), 'traj_t': np.asarray(mon.traj.t, float),
            'ref_rx': np.asarray(mon.reference.rx, float),
            'ref_t': np.asarray(mon.reference.t, float),
            'ref': np.vstack(mon.reference.v) if mon.reference.v else np.zeros((0, 0)),
            'state_rx': np.asarray(mon.state.rx, float),
            'state_t': np.asarray(mon.state.t, float),
            'state': np.vstack(mon.state.v) if mon.state.v else np.zeros((0, 0)),
            'active_rx': np.asarray(mon.active.rx, float),
            'active': np.asarray(mon.active.v, bool),
            'names': np.asarray(mon.names or [], str)}
        for k, (times, pos) in enumerate(mon.traj.v):
            arrays[f'traj_times_{k}'] = np.asarray(times, float)
            arrays[f'traj_values_{k}'] = np.asarray(pos, float)
    path = Path(path)
    np.savez_compressed(path, **arrays)
    return path


def load_streams(path: Path) -> RunStreams:
    """Read a file written by :func:`save_streams`."""
    with np.load(Path(path)) as z:
        n = z['traj_t'].size
        return RunStreams(
            z['traj_rx'], z['traj_t'], [z[f'traj_times_{k}'] for k in range(n)],
            [z[f'traj_values_{k}'] for k in range(n)], z['ref_rx'], z['ref_t'], z['ref'],
            z['state_rx'], z['state_t'], z['state'], z['active_rx'], z['active'],
            [str(s) for s in z['names']])
