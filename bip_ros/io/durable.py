"""Making a rename or a new file durable: fsync of the directory that holds it."""
from __future__ import annotations

import os
from pathlib import Path

__all__ = ['fsync_dir']


def fsync_dir(path: Path) -> None:
    """fsync the directory ``path`` so a rename or a new entry in it survives a power loss
    (a no-op on platforms without directory fsync)."""
    try:
        dir_fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    except OSError:  # pragma: no cover - platforms without directory fsync
        pass
