"""Recovering a bag that ``rosbags`` cannot open (no ``metadata.yaml``, an MCAP file without
footer/summary because the recorder was killed, ...) with the ``mcap`` package's streaming
record reader: records are read in file order until the first incomplete or undecodable one, so
the result holds every message of every complete chunk before the damage."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import yaml

from ...paths import natural_key
from .errors import BagError, one_line
from .raw import RawBag, custom_data, read_metadata_yaml

__all__ = ['mcap_files', 'recover_with_mcap']


def mcap_files(bag: Path) -> list[Path]:
    """The bag's MCAP files: those its metadata lists, else every ``*.mcap`` in natural order."""
    info = read_metadata_yaml(bag)
    if info and isinstance(info.get('relative_file_paths'), list):
        listed = [bag / Path(str(p)).name for p in info['relative_file_paths']]
        listed = [p for p in listed if p.suffix == '.mcap' and p.is_file()]
        if listed:
            return listed
    return sorted((p for p in bag.glob('*.mcap') if p.is_file()), key=natural_key)


def recover_with_mcap(bag: Path, topics: Sequence[str] | None) -> RawBag:
    """Read records in file order until the first incomplete or invalid one (``topics`` None:
    every topic)."""
    from mcap.records import Channel, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    files = mcap_files(bag)
    if not files:
        raise BagError(f'{bag}: no .mcap file to read')
    messages: dict[str, list[tuple[int, bytes]]] = {t: [] for t in topics or ()}
    types: dict[str, str] = {}
    custom = custom_data(read_metadata_yaml(bag))
    n_records = 0
    problems: list[str] = []
    for path in files:
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        try:
            size = path.stat().st_size
            if size == 0:
                raise BagError('file is empty')
            with open(path, 'rb') as fh:
                reader = StreamReader(fh, record_size_limit=size)
                for record in reader.records:
                    n_records += 1
                    if isinstance(record, Schema):
                        schemas[record.id] = record
                    elif isinstance(record, Channel):
                        channels[record.id] = record
                    elif isinstance(record, Message):
                        channel = channels.get(record.channel_id)
                        if channel is not None and topics is None:
                            messages.setdefault(channel.topic, [])
                        if channel is None or channel.topic not in messages:
                            continue
                        schema = schemas.get(channel.schema_id)
                        if schema is None or channel.message_encoding != 'cdr':
                            continue
                        if types.setdefault(channel.topic, schema.name) != schema.name:
                            continue
                        messages[channel.topic].append((record.log_time, bytes(record.data)))
                    elif isinstance(record, Metadata) and record.name == 'rosbag2':
                        try:
                            meta = yaml.safe_load(record.metadata.get('serialized_metadata', ''))
                            if isinstance(meta, dict) and not custom:
                                custom = custom_data(meta)
                        except Exception:
                            pass
        except Exception as exc:  # truncated, corrupt or unreadable: keep what came before
            why = ('cut off inside a record' if type(exc).__name__ == 'EndOfFile'
                   else one_line(exc))
            problems.append(f'{path}: {why}')
            break  # later split files cannot be trusted to follow on
    total = sum(len(v) for v in messages.values())
    if total == 0 and problems:
        raise BagError(f'{problems[0]} (nothing readable)')
    if n_records == 0:
        raise BagError(f'{files[0]}: no MCAP records')
    return RawBag(messages, types, custom, True, str(files[0]) if len(files) == 1 else str(bag))
