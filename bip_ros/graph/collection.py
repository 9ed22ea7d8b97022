"""The demonstration-collection graph (issue 12): which nodes, with which parameters.

The robot plays a library trajectory (``trajectory_player``) while the person reacts; the
``recorder`` writes one bag per demonstration. Nodes:

- ``pam_driver`` (autostart) on backend ``sim`` (plus ``sim_plant``), ``internal`` (the plant
  inside the driver) or ``hardware`` (the real valves, ``valve_io_class``);
- ``trajectory_player`` (autostart), the only publisher on ``/pam/reference``: there is NO
  ``bip_node``/``smoother`` here, as a second publisher there latches the driver's e-stop.
  It publishes at its spec's ``rate_hz`` (10 Hz, the smoother's), under the driver's default
  flood guard on ``/pam/reference``: no per-graph rate overrides;
- the partner: ``sim_partner`` in ``follow`` mode (it watches the robot hand computed from
  ``/pam/state`` and reaches for where it is heading, as the simulator's training set does;
  ``wait_for_restart``: the hand stays at rest until ``/sim_partner/restart``, which the
  collecting session calls before each play, and ``start_delay_s`` 0 so its reaction counts
  from then) or ``tracker_bridge`` (a real person);
- ``recorder`` (``/recorder/start``, ``/recorder/stop``).

:func:`collection_nodes` is the one list (used by ``launch_scripts/collect.launch.py`` and by
:func:`collection_graph`, which starts it as processes). Nothing here imports rclpy except
:func:`start_collection` (the monitor).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bip_ros.graph.processes import Graph

__all__ = ['BACKENDS', 'PARTNERS', 'CollectionOptions', 'collection_nodes', 'collection_graph',
           'start_collection']

BACKENDS = ('sim', 'internal', 'hardware')
PARTNERS = ('sim', 'tracker')


@dataclass
class CollectionOptions:
    """What one collection graph runs (see the module doc)."""

    backend: str = 'sim'
    valve_io_class: str = ''
    partner: str = 'sim'
    library: str = ''                   # '' = the shipped example library
    out_dir: str = 'recordings'         # recorder output folder
    participant_index: int = 0          # sim_partner: which seeded participant
    seed: int = 0
    domain_id: int | None = None
    log_dir: str | None = None
    startup_timeout_s: float = 60.0
    params: dict[str, dict[str, Any]] = field(default_factory=dict)   # per node, win last


def _check(opts: CollectionOptions) -> None:
    if opts.backend not in BACKENDS:
        raise ValueError(f'backend must be one of {", ".join(BACKENDS)}, got {opts.backend!r}')
    if opts.partner not in PARTNERS:
        raise ValueError(f'partner must be one of {", ".join(PARTNERS)}, got {opts.partner!r}')
    if opts.backend == 'hardware' and not opts.valve_io_class:
        raise ValueError("backend 'hardware' needs valve_io_class ('package.module:Class')")
    unknown = set(opts.params) - {'sim_plant', 'pam_driver', 'trajectory_player',
                                  'sim_partner', 'tracker_bridge', 'recorder'}
    if unknown:
        raise ValueError(f'params for nodes not in the collection graph: {sorted(unknown)}')


def collection_nodes(opts: CollectionOptions) -> list[tuple[str, list[str], dict[str, Any]]]:
    """``(node, extra config files, parameter overrides)`` per node, in start order."""
    _check(opts)
    driver = {'backend': opts.backend, 'autostart': True}
    if opts.backend == 'hardware':
        driver['valve_io_class'] = opts.valve_io_class
    player = {'autostart': True}
    if opts.library:
        player['library'] = str(Path(opts.library).resolve())
    nodes: list[tuple[str, list[str], dict[str, Any]]] = []
    if opts.backend == 'sim':
        nodes.append(('sim_plant', ['plant'], {}))
    nodes += [('pam_driver', [], driver), ('trajectory_player', [], player)]
    if opts.partner == 'sim':
        nodes.append(('sim_partner', ['sim_partner'], {
            'mode': 'follow', 'wait_for_restart': True, 'start_delay_s': 0.0,
            'participant_index': int(opts.participant_index), 'seed': int(opts.seed)}))
    else:
        nodes.append(('tracker_bridge', [], {}))
    nodes.append(('recorder', [], {'out_dir': str(Path(opts.out_dir).resolve())}))
    return [(name, files, {**values, **opts.params.get(name, {})})
            for name, files, values in nodes]


def collection_graph(opts: CollectionOptions) -> Graph:
    """Start the collection graph as processes (``python -m bip_ros.ros.nodes.X``, the
    package's params files + the overrides) in one process group; returns the Graph
    (``Graph.stop()`` ends it)."""
    nodes = collection_nodes(opts)
    g = Graph(opts.domain_id, Path(opts.log_dir) if opts.log_dir else None)
    try:
        for name, _files, values in nodes:
            g.start(name, values)
    except BaseException:
        g.stop()
        raise
    return g


def start_collection(opts: CollectionOptions):
    """:func:`collection_graph` plus a :class:`~bip_ros.graph.monitor.Monitor`, returned once
    the driver's supervisor is ``ok`` and the player is active (and, with the simulated
    partner, the hand is seen). Raises RuntimeError (graph stopped) when it does not start."""
    from bip_ros.graph.monitor import Monitor
    g = collection_graph(opts)
    mon = Monitor(g.domain_id)
    try:
        ok = mon.wait_for(lambda m: m.state.rx and (m.hand.rx or opts.partner != 'sim') and
                          m.diag.get('pam_driver: safety', {}).get('state') == 'ok' and
                          m.diag.get('trajectory_player: player', {}).get('lifecycle')
                          == 'active', opts.startup_timeout_s)
        g.require_started(ok, 'driver or player not ready', 'collection graph')
    except BaseException:
        mon.close()
        g.stop()
        raise
    return g, mon
