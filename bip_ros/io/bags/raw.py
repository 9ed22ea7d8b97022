"""A bag's messages as read, before decoding (:class:`RawBag`), and its ``metadata.yaml``: what
the rosbags reader and the mcap recovery path both return."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

__all__ = ['RawBag', 'read_metadata_yaml', 'custom_data']

_YamlLoader = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)


@dataclass
class RawBag:
    """Raw messages per topic as read from a bag, before decoding."""

    messages: dict[str, list[tuple[int, bytes]]]   # topic -> [(log time ns, cdr bytes)]
    types: dict[str, str]                           # topic -> message type
    custom_data: dict[str, str]
    recovered: bool
    source: str                                     # file or bag named in errors


def read_metadata_yaml(bag: Path) -> dict | None:
    """The ``rosbag2_bagfile_information`` mapping of ``bag/metadata.yaml``; None if unreadable."""
    path = bag / 'metadata.yaml'
    try:
        with open(path, encoding='utf8') as fh:
            dct = yaml.load(fh, Loader=_YamlLoader)
        info = dct['rosbag2_bagfile_information']
        return info if isinstance(info, dict) else None
    except Exception:
        return None


def custom_data(info: dict | None) -> dict[str, str]:
    """The ``custom_data`` of a metadata mapping as strings ({} when absent or malformed)."""
    custom = (info or {}).get('custom_data') or {}
    if not isinstance(custom, dict):
        return {}
    return {str(k): str(v) for k, v in custom.items()}
