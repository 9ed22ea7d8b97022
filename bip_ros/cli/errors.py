"""The command line's error type and the library errors it reports as one line + exit 2."""
from __future__ import annotations

__all__ = ['CliError', 'reported_errors']


class CliError(Exception):
    """A bad command-line argument: the command ends with a one-line message."""


def reported_errors() -> tuple[type[BaseException], ...]:
    """Errors a command ends with ``bip-ros: error: <first line>`` and exit 2: the command
    line's own, every library layer's (ValueError subclasses: ModelError, BagError, DataError,
    InputError, DatasetError, ConfigError, ...), the graph's, and missing files."""
    from bip_ros.core.model import ModelError
    from bip_ros.graph.errors import GraphError
    return (CliError, ModelError, GraphError, FileNotFoundError, ValueError)
