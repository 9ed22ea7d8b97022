"""The graph layer's error: a run of the node graph that cannot go as asked."""
from __future__ import annotations

__all__ = ['GraphError']


class GraphError(RuntimeError):
    """A bad run option, or a graph that did not start (the message says which)."""
