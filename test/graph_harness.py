"""The graph-test rig shared by test/graph: a graph run that always stops, the samples the
prediction is scored on, and a bag's content hash.

- :func:`running_graph`: ``start_graph(opts)`` as a context manager yielding a
  :class:`GraphRun` (``g``, ``mon``); on exit the monitor is closed and the graph stopped, its
  exit codes in ``run.exits``, whatever happened inside.
- :func:`scored_samples`: the /pam/state stamps, values, predictions and the mask of the
  samples ``bip_ros.graph.analysis.summarize`` scores the prediction on, for a test's own
  baseline on the same samples.
- :func:`tree_hash`: one hash of every file under a folder (relative names and bytes).

Importing it starts nothing; the graph tests spawn their nodes as processes.
"""
from __future__ import annotations

import hashlib
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from bip_ros.graph.analysis import active_spans, in_spans, predicted_at
from bip_ros.graph.handshake import RunOptions, start_graph


@dataclass
class GraphRun:
    """A started graph (``g``: the launcher, ``mon``: the monitor) and, once stopped, the
    nodes' exit codes."""

    g: Any
    mon: Any
    exits: dict[str, int] = field(default_factory=dict)


@contextmanager
def running_graph(opts: RunOptions) -> Iterator[GraphRun]:
    """Start the graph of ``opts``; close the monitor and stop the graph on the way out."""
    g, mon = start_graph(opts)
    run = GraphRun(g, mon)
    try:
        yield run
    finally:
        mon.close()
        run.exits = g.stop()


def scored_samples(mon, t1: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(stamps, measured, predicted, mask)`` of /pam/state up to now; ``mask`` selects the
    samples ``summarize(mon, t0, t1)`` scores the prediction on (a prediction exists, inside an
    active span from 1 s after its start)."""
    with mon.lock:
        st_t = np.asarray(mon.state.t)
        st = np.vstack(mon.state.v) if mon.state.v else np.zeros((0, len(mon.names or [])))
        pred = predicted_at(mon, st_t)
        spans = active_spans(mon, t1)
    return st_t, st, pred, np.all(np.isfinite(pred), axis=1) & in_spans(st_t, spans)


def tree_hash(path: Path) -> str:
    """SHA-256 over every file under ``path``: its relative name, then its bytes, sorted."""
    h = hashlib.sha256()
    for f in sorted(p for p in Path(path).rglob('*') if p.is_file()):
        h.update(str(f.relative_to(path)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()
