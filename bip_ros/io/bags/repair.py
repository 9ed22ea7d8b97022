"""Repairing the bag of a killed recorder (``bip-ros bags repair PATH``).

A recorder killed mid-write leaves an MCAP file without footer, summary and index, and no
``metadata.yaml``: only a stream reader gets at its messages. :func:`repair_bag` reads every
complete record in file order (as :mod:`.recover` does, keeping every topic and schema),
writes them into a new, indexed MCAP file, then writes ``metadata.yaml`` (rosbag2 version 9:
topics with their types, offered QoS and message counts, start and duration, custom_data
where the damaged file still had it), so rosbags, mcap's indexed reader and ``ros2 bag info``
open the bag. The damaged file is kept beside it as ``<name>.mcap.damaged``.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from .errors import BagError, one_line
from .raw import custom_data, read_metadata_yaml
from .recover import mcap_files

__all__ = ['RepairResult', 'repair_bag', 'opens_cleanly']


@dataclass
class RepairResult:
    """What :func:`repair_bag` did."""

    bag: Path
    repaired: bool                  # False: the bag opened already, nothing written
    messages: int = 0
    topics: dict[str, int] = field(default_factory=dict)
    problem: str = ''               # where the damaged file ended


def opens_cleanly(bag: Path) -> bool:
    """Whether rosbags opens ``bag`` and reads every message."""
    try:
        from rosbags.rosbag2 import Reader
        with Reader(bag) as reader:
            for _ in reader.messages():
                pass
        return True
    except Exception:  # noqa: BLE001 - any failure means: needs repair
        return False


def _read_records(path: Path):
    """(schemas, channels, messages, rosbag2 metadata or None, problem) of a damaged file."""
    from mcap.records import Channel, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    schemas, channels, messages, meta, problem = {}, {}, [], None, ''
    try:
        size = path.stat().st_size
        with open(path, 'rb') as fh:
            for record in StreamReader(fh, record_size_limit=max(size, 1)).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message) and record.channel_id in channels:
                    messages.append(record)
                elif isinstance(record, Metadata) and record.name == 'rosbag2':
                    meta = record.metadata.get('serialized_metadata')
    except Exception as exc:  # noqa: BLE001 - truncated or corrupt: keep what came before
        problem = 'cut off inside a record' if type(exc).__name__ == 'EndOfFile' \
            else one_line(exc)
    return schemas, channels, messages, meta, problem


def _qos(channel) -> list:
    text = (channel.metadata or {}).get('offered_qos_profiles', '')
    try:
        value = yaml.safe_load(text) if text else None
    except yaml.YAMLError:
        value = None
    return value if isinstance(value, list) else []


def _write_mcap(out: Path, schemas, channels, messages) -> None:
    from mcap.writer import Writer
    with open(out, 'wb') as fh:
        writer = Writer(fh)
        writer.start(profile='ros2', library='bip_ros repair')
        schema_ids = {sid: writer.register_schema(s.name, s.encoding, s.data)
                      for sid, s in schemas.items()}
        channel_ids = {cid: writer.register_channel(c.topic, c.message_encoding,
                                                    schema_ids.get(c.schema_id, 0),
                                                    dict(c.metadata or {}))
                       for cid, c in channels.items()}
        for m in messages:
            writer.add_message(channel_ids[m.channel_id], m.log_time, m.data, m.publish_time,
                               m.sequence)
        writer.finish()
        fh.flush()
        os.fsync(fh.fileno())


def _metadata(name: str, schemas, channels, messages, custom: dict) -> dict:
    times = [m.log_time for m in messages]
    start, end = (min(times), max(times)) if times else (0, 0)
    counts: dict[int, int] = {}
    for m in messages:
        counts[m.channel_id] = counts.get(m.channel_id, 0) + 1
    topics = []
    for cid, c in channels.items():
        schema = schemas.get(c.schema_id)
        topics.append({'message_count': counts.get(cid, 0), 'topic_metadata': {
            'name': c.topic, 'type': schema.name if schema else '',
            'serialization_format': c.message_encoding, 'offered_qos_profiles': _qos(c),
            'type_description_hash': ''}})
    duration = {'nanoseconds': int(end - start)}
    return {'rosbag2_bagfile_information': {
        'version': 9, 'storage_identifier': 'mcap', 'duration': duration,
        'starting_time': {'nanoseconds_since_epoch': int(start)},
        'message_count': len(messages), 'topics_with_message_count': topics,
        'compression_format': '', 'compression_mode': '', 'relative_file_paths': [name],
        'files': [{'path': name, 'starting_time': {'nanoseconds_since_epoch': int(start)},
                   'duration': duration, 'message_count': len(messages)}],
        'custom_data': custom, 'ros_distro': 'bip_ros-repair'}}


def repair_bag(bag: str | Path, force: bool = False) -> RepairResult:
    """Rebuild ``bag`` (module doc); with ``force`` also when rosbags opens it already.
    Raises ``BagError`` when there is nothing to recover."""
    bag = Path(bag)
    if not bag.is_dir():
        raise BagError(f'{bag}: no such bag directory')
    if not force and opens_cleanly(bag):
        return RepairResult(bag, False)
    files = [p for p in mcap_files(bag) if not p.name.endswith('.repaired.mcap')]
    if len(files) != 1:
        raise BagError(f'{bag}: expected one .mcap file, found {len(files)}')
    src = files[0]
    schemas, channels, messages, meta, problem = _read_records(src)
    if not channels:
        raise BagError(f'{src}: no readable channel ({problem or "empty"})')
    custom = custom_data(read_metadata_yaml(bag))
    if not custom and meta:
        try:
            custom = custom_data(yaml.safe_load(meta))
        except yaml.YAMLError:
            pass
    tmp = bag / f'.{src.stem}.repaired.mcap'
    _write_mcap(tmp, schemas, channels, messages)
    damaged = src.with_name(src.name + '.damaged')
    os.replace(src, damaged)
    os.replace(tmp, src)
    doc = _metadata(src.name, schemas, channels, messages, custom)
    meta_tmp = bag / '.metadata.yaml.tmp'
    meta_tmp.write_text(yaml.safe_dump(doc, sort_keys=False))
    os.replace(meta_tmp, bag / 'metadata.yaml')
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in doc['rosbag2_bagfile_information']['topics_with_message_count']}
    return RepairResult(bag, True, len(messages), counts, problem)
