"""Demonstration bags: rosbag2 directories in MCAP storage, written and read without ROS.

A demonstration bag holds ``/human/right_hand`` (``geometry_msgs/msg/PointStamped``),
``/pam/reference`` and ``/pam/state`` (``sensor_msgs/msg/JointState``, ``position`` in Pa);
descriptive facts live in the metadata ``custom_data``.

Writing goes through ``rosbags`` (metadata version 9, MCAP storage) into a hidden sibling
directory that is renamed onto the final name only once the bag is complete, so a crash never
leaves a half-written bag under the name asked for.

Reading goes through ``rosbags`` first. A bag it cannot open (no ``metadata.yaml``, an MCAP file
without footer/summary because the recorder was killed, ...) is recovered with the ``mcap``
package's streaming record reader: records are read in file order until the first incomplete or
undecodable one, so the result holds every message of every complete chunk before the damage.
Anything that cannot be read raises :class:`BagError` naming the bag or the file; no other
exception escapes the public functions for damaged input.

Nothing here imports ``rclpy``.
"""
from __future__ import annotations

import math
import os
import shutil
import tempfile
import time
import warnings
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Iterable, NamedTuple, Sequence

import numpy as np
import yaml

from ..paths import natural_key
from .recording import Recording
from .stamps import ns_to_parts, ns_to_sec_array, parts_to_ns, sec_to_ns_array

__all__ = [
    'BagError',
    'BagRecoveryWarning',
    'Stream',
    'HAND_TOPIC',
    'REFERENCE_TOPIC',
    'STATE_TOPIC',
    'HAND_DOF_NAMES',
    'START_TIME_KEY',
    'ChunkedBagWriter',
    'write_recording',
    'read_recording',
    'read_streams',
    'resample',
    'load_demonstration',
    'find_bags',
]

HAND_TOPIC = '/human/right_hand'
REFERENCE_TOPIC = '/pam/reference'
STATE_TOPIC = '/pam/state'
HAND_DOF_NAMES = ['hand_x', 'hand_y', 'hand_z']

POINT_STAMPED = 'geometry_msgs/msg/PointStamped'
POSE_STAMPED = 'geometry_msgs/msg/PoseStamped'
JOINT_STATE = 'sensor_msgs/msg/JointState'
SUPPORTED_TYPES = (POINT_STAMPED, POSE_STAMPED, JOINT_STATE)

#: custom_data key holding the absolute time (ns) that the recording's relative times start from;
#: it makes ``read_recording(write_recording(r))`` reproduce ``r``'s times exactly, and is removed
#: from ``Recording.info`` on reading.
START_TIME_KEY = 'bip_ros.start_time_ns'

#: MCAP chunk size used by :func:`write_recording`: small enough that a bag cut off mid-write loses
#: little, large enough not to cost throughput.
DEFAULT_CHUNK_SIZE = 64 * 1024


_YamlLoader = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)


class BagError(ValueError):
    """A bag that cannot be written or read; the message is one line naming the bag or file."""


class BagRecoveryWarning(UserWarning):
    """A damaged bag was read only in part (up to its last complete chunk)."""


class Stream(NamedTuple):
    """One topic's samples: ``t`` (N,) s from the bag's origin, ``values`` (N, d), column names."""

    t: np.ndarray
    values: np.ndarray
    names: list[str]


# --------------------------------------------------------------------------------------------
# rosbags plumbing
# --------------------------------------------------------------------------------------------

@lru_cache(maxsize=1)
def _typestore():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def _qos(reliable: bool, depth: int):
    """An offered QoS profile the way a Jazzy publisher reports it (infinite durations)."""
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)
    infinite = QosTime(9223372036, 854775807)
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=depth,
        reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        durability=QosDurability.VOLATILE,
        deadline=infinite,
        lifespan=infinite,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=infinite,
        avoid_ros_namespace_conventions=False,
    )


def _one_line(exc: BaseException) -> str:
    text = ' '.join(str(exc).split()) or type(exc).__name__
    return text if len(text) < 300 else text[:297] + '...'


# --------------------------------------------------------------------------------------------
# writing
# --------------------------------------------------------------------------------------------

def _to_ns(t: np.ndarray, start_ns: int, what: str) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(t)):
        raise BagError(f'{what}: times must be finite')
    try:
        rel = sec_to_ns_array(t)
    except ValueError as exc:
        raise BagError(f'{what}: {exc}') from None
    ns = rel + np.int64(start_ns)
    if ns.size and (ns.min() < 0 or ns.max() >= 2**63 - 1):
        raise BagError(f'{what}: absolute stamps out of range (start {start_ns} ns)')
    return ns


class ChunkedBagWriter:
    """A rosbag2 (metadata v9, MCAP) writer that closes its chunks at ``chunk_size`` bytes.

    rosbags closes MCAP chunks at 1 MiB; closing them earlier means a file cut off mid-write
    (recorder killed) loses at most one small chunk. With ``flush=True`` every closed chunk is
    also handed to the OS, so a SIGKILL keeps it. Use as a context manager::

        with ChunkedBagWriter(path, {'participant': 'P01'}) as w:
            conn = w.add_connection('/human/right_hand', 'geometry_msgs/msg/PointStamped')
            w.write(conn, stamp_ns, cdr_bytes)

    ``path`` must not exist; it is created and written in place (callers that want an atomic
    bag write into a staging directory, as :func:`write_recording` does).
    """

    def __init__(self, path, custom_data: dict[str, str] | None = None,
                 chunk_size: int = DEFAULT_CHUNK_SIZE, flush: bool = False) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer
        if int(chunk_size) < 1:
            raise BagError(f'{path}: chunk_size must be positive, got {chunk_size}')
        self.path = Path(path)
        self.chunk_size = int(chunk_size)
        self.flush = bool(flush)
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        for key, value in (custom_data or {}).items():
            self._writer.set_custom_data(str(key), str(value))
        self._storage = None
        self._hook = False
        self.count = 0

    def open(self) -> 'ChunkedBagWriter':
        self._writer.open()
        storage = self._storage = getattr(self._writer, 'storage', None)
        # uses rosbags' storage internals where they exist (checked, not assumed)
        self._hook = (hasattr(storage, 'close_chunk') and hasattr(storage, 'chunk')
                      and hasattr(getattr(storage, 'chunk'), 'bio'))
        return self

    def add_connection(self, topic: str, msgtype: str, qos=None):
        qos = qos if qos is not None else _qos(False, 5)
        return self._writer.add_connection(topic, msgtype, typestore=_typestore(),
                                           offered_qos_profiles=[qos])

    def write(self, conn, stamp_ns: int, raw: bytes | memoryview) -> None:
        self._writer.write(conn, int(stamp_ns), raw)
        self.count += 1
        if self._hook and self._storage.chunk.bio.tell() >= self.chunk_size:
            self._storage.close_chunk()
            if self.flush:
                bio = getattr(self._storage, 'bio', None)
                if bio is not None:
                    bio.flush()

    def close(self) -> None:
        self._writer.close()

    def __enter__(self) -> 'ChunkedBagWriter':
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()


def write_recording(bag_dir, recording: Recording, start_time_ns: int | None = None,
                    frame_id: str = 'base_link', chunk_size: int = DEFAULT_CHUNK_SIZE, *,
                    hand_topic: str = HAND_TOPIC, reference_topic: str = REFERENCE_TOPIC,
                    state_topic: str = STATE_TOPIC) -> Path:
    """Write ``recording`` as a rosbag2 directory (metadata version 9, MCAP storage).

    Stamps (header and log time) are ``start_time_ns`` + ``t`` in whole ns (nearest); ``start_time_ns``
    defaults to the current wall-clock time. ``recording.info`` goes into ``custom_data`` with
    :data:`START_TIME_KEY` added. The bag is written into a hidden sibling directory and renamed
    onto ``bag_dir`` when complete. Returns ``bag_dir`` as a Path.

    Raises:
        BagError: ``bag_dir`` exists already, the recording cannot be stamped, or writing failed.
    """
    final = Path(bag_dir)
    if final.exists() or final.is_symlink():
        raise BagError(f'{final} exists already; not overwriting a bag')
    if not isinstance(recording, Recording):
        raise BagError(f'{final}: expected a Recording, got {type(recording).__name__}')
    if int(chunk_size) < 1:
        raise BagError(f'{final}: chunk_size must be positive, got {chunk_size}')
    if start_time_ns is None:
        start_time_ns = time.time_ns()
    start_time_ns = int(start_time_ns)
    names = [str(n) for n in recording.muscle_names]

    streams = [
        (hand_topic, POINT_STAMPED, _to_ns(recording.hand_t, start_time_ns, 'hand'),
         recording.hand, _qos(False, 5)),
        (reference_topic, JOINT_STATE,
         _to_ns(recording.reference_t, start_time_ns, 'reference'), recording.reference,
         _qos(True, 10)),
        (state_topic, JOINT_STATE, _to_ns(recording.state_t, start_time_ns, 'state'),
         recording.state, _qos(False, 5)),
    ]
    if len({s[0] for s in streams}) != 3:
        raise BagError(f'{final}: the three topic names must differ')

    ts = _typestore()
    Header = ts.types['std_msgs/msg/Header']
    Time = ts.types['builtin_interfaces/msg/Time']
    Point = ts.types['geometry_msgs/msg/Point']
    PointStamped = ts.types[POINT_STAMPED]
    JointState = ts.types[JOINT_STATE]
    empty = np.zeros(0, dtype=np.float64)

    def header(ns: int):
        sec, nanosec = ns_to_parts(ns)
        return Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=frame_id)

    def serialize(kind: int, ns: int, row: np.ndarray) -> bytes:
        if kind == 0:
            msg = PointStamped(header=header(ns),
                               point=Point(x=float(row[0]), y=float(row[1]), z=float(row[2])))
            return ts.serialize_cdr(msg, POINT_STAMPED)
        msg = JointState(header=header(ns), name=names,
                         position=np.ascontiguousarray(row, dtype=np.float64),
                         velocity=empty, effort=empty)
        return ts.serialize_cdr(msg, JOINT_STATE)

    # interleave the three streams in log-time order, as a recorder would
    kinds = np.concatenate([np.full(len(s[2]), i) for i, s in enumerate(streams)])
    idx = np.concatenate([np.arange(len(s[2])) for s in streams])
    stamps = np.concatenate([s[2] for s in streams])
    order = np.argsort(stamps, kind='stable')

    final.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f'.{final.name}.', suffix='.partial', dir=final.parent))
    tmp_bag = stage / final.name
    try:
        custom = {str(k): str(v) for k, v in recording.info.items()}
        custom[START_TIME_KEY] = str(start_time_ns)
        with ChunkedBagWriter(tmp_bag, custom, chunk_size) as writer:
            conns = [writer.add_connection(topic, msgtype, qos)
                     for topic, msgtype, _, _, qos in streams]
            for j in order:
                kind, i = int(kinds[j]), int(idx[j])
                ns = int(stamps[j])
                writer.write(conns[kind], ns, serialize(kind, ns, streams[kind][3][i]))
        for path in tmp_bag.iterdir():
            with open(path, 'rb') as fh:
                os.fsync(fh.fileno())
        if final.exists() or final.is_symlink():
            raise BagError(f'{final} appeared while writing; not overwriting a bag')
        os.rename(tmp_bag, final)
        try:
            dir_fd = os.open(final.parent, os.O_RDONLY)
            try:
                os.fsync(dir_fd)
            finally:
                os.close(dir_fd)
        except OSError:  # pragma: no cover - platforms without directory fsync
            pass
    except BagError:
        raise
    except Exception as exc:
        raise BagError(f'{final}: writing failed: {_one_line(exc)}') from exc
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return final


# --------------------------------------------------------------------------------------------
# reading raw messages
# --------------------------------------------------------------------------------------------

@dataclass
class _Raw:
    """Raw messages per topic as read from a bag, before decoding."""

    messages: dict[str, list[tuple[int, bytes]]]   # topic -> [(log time ns, cdr bytes)]
    types: dict[str, str]                           # topic -> message type
    custom_data: dict[str, str]
    recovered: bool
    source: str                                     # file or bag named in errors


def _read_metadata_yaml(bag: Path) -> dict | None:
    path = bag / 'metadata.yaml'
    try:
        with open(path, encoding='utf8') as fh:
            dct = yaml.load(fh, Loader=_YamlLoader)
        info = dct['rosbag2_bagfile_information']
        return info if isinstance(info, dict) else None
    except Exception:
        return None


def _custom_data(info: dict | None) -> dict[str, str]:
    custom = (info or {}).get('custom_data') or {}
    if not isinstance(custom, dict):
        return {}
    return {str(k): str(v) for k, v in custom.items()}


def _read_with_rosbags(bag: Path, topics: Sequence[str]) -> _Raw:
    from rosbags.rosbag2 import Reader

    messages: dict[str, list[tuple[int, bytes]]] = {t: [] for t in topics}
    types: dict[str, str] = {}
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic in messages]
        for conn in conns:
            if types.setdefault(conn.topic, conn.msgtype) != conn.msgtype:
                raise BagError(f'{bag}: topic {conn.topic} has two message types '
                               f'({types[conn.topic]}, {conn.msgtype})')
        if conns:
            for conn, stamp, raw in reader.messages(connections=conns):
                messages[conn.topic].append((stamp, bytes(raw)))
    return _Raw(messages, types, _custom_data(_read_metadata_yaml(bag)), False, str(bag))


def _mcap_files(bag: Path) -> list[Path]:
    info = _read_metadata_yaml(bag)
    if info and isinstance(info.get('relative_file_paths'), list):
        listed = [bag / Path(str(p)).name for p in info['relative_file_paths']]
        listed = [p for p in listed if p.suffix == '.mcap' and p.is_file()]
        if listed:
            return listed
    return sorted((p for p in bag.glob('*.mcap') if p.is_file()), key=natural_key)


def _recover_with_mcap(bag: Path, topics: Sequence[str]) -> _Raw:
    """Read records in file order until the first incomplete or invalid one."""
    from mcap.records import Channel, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    files = _mcap_files(bag)
    if not files:
        raise BagError(f'{bag}: no .mcap file to read')
    messages: dict[str, list[tuple[int, bytes]]] = {t: [] for t in topics}
    types: dict[str, str] = {}
    custom = _custom_data(_read_metadata_yaml(bag))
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
                                custom = _custom_data(meta)
                        except Exception:
                            pass
        except Exception as exc:  # truncated, corrupt or unreadable: keep what came before
            why = ('cut off inside a record' if type(exc).__name__ == 'EndOfFile'
                   else _one_line(exc))
            problems.append(f'{path}: {why}')
            break  # later split files cannot be trusted to follow on
    total = sum(len(v) for v in messages.values())
    if total == 0 and problems:
        raise BagError(f'{problems[0]} (nothing readable)')
    if n_records == 0:
        raise BagError(f'{files[0]}: no MCAP records')
    return _Raw(messages, types, custom, True, str(files[0]) if len(files) == 1 else str(bag))


def _read_raw(bag_dir, topics: Sequence[str]) -> _Raw:
    bag = Path(bag_dir)
    if not bag.exists():
        raise BagError(f'{bag}: no such bag')
    if not bag.is_dir():
        raise BagError(f'{bag}: a bag is a directory (metadata.yaml + *.mcap)')
    try:
        return _read_with_rosbags(bag, topics)
    except BagError:
        raise
    except Exception as exc:
        reason = _one_line(exc)
    try:
        raw = _recover_with_mcap(bag, topics)
    except BagError as exc:
        raise BagError(f'{exc}; rosbags: {reason}') from None
    except Exception as exc:  # pragma: no cover - defensive: never a traceback
        raise BagError(f'{bag}: unreadable ({_one_line(exc)}); rosbags: {reason}') from None
    warnings.warn(f'{bag}: damaged bag read up to its last complete chunk ({reason})',
                  BagRecoveryWarning, stacklevel=3)
    return raw


# --------------------------------------------------------------------------------------------
# decoding
# --------------------------------------------------------------------------------------------

def _decode(raw: _Raw, topic: str) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Decode one topic into (stamps ns (N,) int64, values (N, d), names)."""
    from rosbags.serde import SerdeError

    msgtype = raw.types.get(topic)
    msgs = raw.messages.get(topic, [])
    if msgtype is None:
        raise BagError(f'{raw.source}: topic {topic} not in the bag')
    if msgtype not in SUPPORTED_TYPES:
        raise BagError(f'{raw.source}: topic {topic} has type {msgtype}; '
                       f'supported: {", ".join(SUPPORTED_TYPES)}')
    if not msgs:
        raise BagError(f'{raw.source}: topic {topic} has no messages')
    ts = _typestore()
    stamps = np.empty(len(msgs), dtype=np.int64)
    logs = np.empty(len(msgs), dtype=np.int64)
    rows: list[np.ndarray] = []
    names: list[str] | None = None
    n_ok = 0
    for k, (log_ns, data) in enumerate(msgs):
        try:
            msg = ts.deserialize_cdr(data, msgtype)
        except (SerdeError, Exception) as exc:
            if raw.recovered and n_ok:
                break  # a damaged tail: keep the prefix
            raise BagError(f'{raw.source}: topic {topic} message {k}: {_one_line(exc)}') from None
        stamp = msg.header.stamp
        stamps[k] = parts_to_ns(stamp.sec, stamp.nanosec)
        logs[k] = log_ns
        if msgtype == JOINT_STATE:
            msg_names = list(msg.name)
            position = np.asarray(msg.position, dtype=float)
            if len(position) != len(msg_names):
                raise BagError(f'{raw.source}: topic {topic} message {k}: {len(msg_names)} names '
                               f'but {len(position)} positions')
            if names is None:
                names = msg_names
            elif msg_names != names:
                if sorted(msg_names) != sorted(names):
                    raise BagError(f'{raw.source}: topic {topic} message {k}: joint names '
                                   f'differ from the first message')
                where = {n: i for i, n in enumerate(msg_names)}
                position = position[[where[n] for n in names]]
            rows.append(position)
        else:
            p = msg.point if msgtype == POINT_STAMPED else msg.pose.position
            rows.append(np.array([p.x, p.y, p.z], dtype=float))
            names = ['x', 'y', 'z']
        n_ok = k + 1
    stamps, logs = stamps[:n_ok], logs[:n_ok]
    if not np.any(stamps):
        stamps = logs  # unstamped headers: fall back to the log time
    values = np.vstack(rows) if rows else np.zeros((0, len(names or [])))
    return stamps, values, list(names or [])


def _origin_ns(raw: _Raw, stamps: Iterable[np.ndarray]) -> int:
    text = raw.custom_data.get(START_TIME_KEY)
    if text is not None:
        try:
            return int(text)
        except ValueError:
            pass
    firsts = [int(s.min()) for s in stamps if len(s)]
    return min(firsts) if firsts else 0


def _relative(stamps: np.ndarray, origin: int) -> np.ndarray:
    return ns_to_sec_array(stamps, origin)


def read_recording(bag_dir, hand_topic: str = HAND_TOPIC, reference_topic: str = REFERENCE_TOPIC,
                   state_topic: str = STATE_TOPIC) -> Recording:
    """Read a demonstration bag into a :class:`Recording`.

    Times are seconds from the bag's :data:`START_TIME_KEY` (written by :func:`write_recording`)
    or, for other bags, from the earliest first stamp of the three topics. Stamps are the
    messages' ``header.stamp`` (the log time where headers are unstamped).

    Raises:
        BagError: missing bag, file or topic, corrupt or empty data, inconsistent muscle names.
        A damaged bag that could be read in part emits :class:`BagRecoveryWarning` instead.
    """
    topics = [hand_topic, reference_topic, state_topic]
    raw = _read_raw(bag_dir, topics)
    for topic in topics:  # name every missing topic before decoding anything
        if topic not in raw.types:
            raise BagError(f'{raw.source}: topic {topic} not in the bag')
    hand_ns, hand, _ = _decode(raw, hand_topic)
    ref_ns, ref, ref_names = _decode(raw, reference_topic)
    state_ns, state, state_names = _decode(raw, state_topic)
    if hand.shape[1] != 3:
        raise BagError(f'{raw.source}: topic {hand_topic} does not carry positions')
    if ref_names != state_names:
        if sorted(ref_names) != sorted(state_names):
            raise BagError(f'{raw.source}: {reference_topic} and {state_topic} name different '
                           f'muscles')
        where = {n: i for i, n in enumerate(ref_names)}
        ref = ref[:, [where[n] for n in state_names]]
    origin = _origin_ns(raw, (hand_ns, ref_ns, state_ns))
    info = {k: v for k, v in raw.custom_data.items() if k != START_TIME_KEY}
    return Recording(hand_t=_relative(hand_ns, origin), hand=hand,
                     reference_t=_relative(ref_ns, origin), reference=ref,
                     state_t=_relative(state_ns, origin), state=state,
                     muscle_names=state_names, info=info)


def read_streams(bag_dir, topics: Sequence[str]) -> dict[str, Stream]:
    """Read the named topics of any bag (PointStamped, PoseStamped position, JointState position).

    Returns ``{topic: Stream(t, values, names)}`` with ``t`` in seconds from the bag's start
    (:data:`START_TIME_KEY` if present, else the earliest first stamp among ``topics``).

    Raises:
        BagError: as :func:`read_recording`, naming the first missing topic.
    """
    topics = list(dict.fromkeys(topics))
    if not topics:
        raise BagError(f'{bag_dir}: no topics asked for')
    raw = _read_raw(bag_dir, topics)
    for topic in topics:
        if topic not in raw.types:
            raise BagError(f'{raw.source}: topic {topic} not in the bag')
    decoded = {topic: _decode(raw, topic) for topic in topics}
    origin = _origin_ns(raw, (d[0] for d in decoded.values()))
    return {topic: Stream(_relative(ns, origin), values, names)
            for topic, (ns, values, names) in decoded.items()}


# --------------------------------------------------------------------------------------------
# resampling
# --------------------------------------------------------------------------------------------

def _clean(t: np.ndarray, values: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray]:
    """Sort by time and drop repeated stamps (the first sample of a stamp is kept)."""
    t = np.asarray(t, dtype=float)
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        values = values[:, None]
    if t.ndim != 1 or values.shape[0] != t.shape[0]:
        raise BagError(f'stream {what}: times {t.shape} and values {values.shape} do not match')
    finite = np.isfinite(t) & np.all(np.isfinite(values), axis=1)
    t, values = t[finite], values[finite]
    order = np.argsort(t, kind='stable')
    t, values = t[order], values[order]
    keep = np.ones(len(t), dtype=bool)
    keep[1:] = np.diff(t) > 0
    return t[keep], values[keep]


def resample(streams: dict, rate_hz: float, reference: str | None = None
             ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Linearly interpolate every stream onto one time base over their common overlap.

    ``streams`` maps names to ``(t, values[, names])``. The base steps ``1 / rate_hz`` from the
    first instant every stream covers, anchored on ``reference``'s own stamps when given (so at
    that stream's rate its samples are reproduced), up to the last instant every stream covers.
    Stamps are sorted and duplicates dropped first; non-finite samples are dropped.

    Returns ``(t (T,), {name: (T, d)})``.

    Raises:
        BagError: no streams, a bad rate, a stream with fewer than 2 distinct stamps, or no
        overlap of at least one sample.
    """
    if not streams:
        raise BagError('resample: no streams')
    rate_hz = float(rate_hz)
    if not math.isfinite(rate_hz) or rate_hz <= 0:
        raise BagError(f'resample: rate must be a positive number of Hz, got {rate_hz}')
    if reference is not None and reference not in streams:
        raise BagError(f'resample: reference stream {reference} not among the streams')
    clean = {}
    for name, stream in streams.items():
        t, values = _clean(stream[0], stream[1], name)
        if len(t) < 2:
            raise BagError(f'resample: stream {name} has fewer than 2 distinct stamps')
        clean[name] = (t, values)
    lo = max(t[0] for t, _ in clean.values())
    hi = min(t[-1] for t, _ in clean.values())
    if hi < lo:
        raise BagError(f'resample: streams do not overlap in time ({lo:.3f} s > {hi:.3f} s)')
    step = 1.0 / rate_hz
    anchor = clean[reference][0][0] if reference is not None else lo
    eps = 1e-9 * rate_hz  # a nanosecond, in samples
    k0 = math.ceil((lo - anchor) * rate_hz - eps)
    k1 = math.floor((hi - anchor) * rate_hz + eps)
    if k1 < k0:
        raise BagError('resample: the streams overlap for less than one sample')
    base = anchor + np.arange(k0, k1 + 1) * step
    base = np.clip(base, lo, hi)
    out = {}
    for name, (t, values) in clean.items():
        out[name] = np.column_stack([np.interp(base, t, values[:, j])
                                     for j in range(values.shape[1])])
    return base, out


def load_demonstration(bag_dir, rate_hz: float = 30.0, observed_topic: str = HAND_TOPIC,
                       controlled_topic: str = STATE_TOPIC
                       ) -> tuple[np.ndarray, list[str], dict[str, str]]:
    """One demonstration as a ``(T, 3 + n_muscles)`` array sampled at ``rate_hz``.

    Columns are the hand position (``hand_x, hand_y, hand_z``) then the controlled topic's
    pressures, on a time base anchored on the hand's stamps over the overlap of both streams.
    Returns ``(array, dof_names, info)`` with ``info`` the bag's custom_data.

    Raises:
        BagError: as :func:`read_streams`, or when the streams do not overlap.
    """
    if observed_topic == controlled_topic:
        raise BagError(f'{bag_dir}: observed and controlled topics are both {observed_topic}')
    raw = _read_raw(bag_dir, [observed_topic, controlled_topic])
    for topic in (observed_topic, controlled_topic):
        if topic not in raw.types:
            raise BagError(f'{raw.source}: topic {topic} not in the bag')
    obs_ns, obs, obs_names = _decode(raw, observed_topic)
    ctl_ns, ctl, ctl_names = _decode(raw, controlled_topic)
    if obs.shape[1] != 3:
        raise BagError(f'{raw.source}: observed topic {observed_topic} must carry a position '
                       f'(x, y, z), it has {obs.shape[1]} values')
    origin = _origin_ns(raw, (obs_ns, ctl_ns))
    try:
        _, out = resample({observed_topic: (_relative(obs_ns, origin), obs),
                           controlled_topic: (_relative(ctl_ns, origin), ctl)},
                          rate_hz, reference=observed_topic)
    except BagError as exc:
        raise BagError(f'{raw.source}: {exc}') from None
    data = np.hstack([out[observed_topic], out[controlled_topic]])
    info = {k: v for k, v in raw.custom_data.items() if k != START_TIME_KEY}
    return data, HAND_DOF_NAMES + list(ctl_names), info


# --------------------------------------------------------------------------------------------
# finding bags
# --------------------------------------------------------------------------------------------

def _is_bag(path: Path) -> bool:
    return path.is_dir() and ((path / 'metadata.yaml').is_file() or
                              any(p.is_file() for p in path.glob('*.mcap')))


def find_bags(path) -> list[Path]:
    """``[path]`` if ``path`` is a bag directory, else its bag subdirectories in natural order.

    Hidden entries (such as a write in progress) are skipped.

    Raises:
        BagError: ``path`` does not exist or holds no bag.
    """
    root = Path(path)
    if not root.exists():
        raise BagError(f'{root}: no such file or directory')
    if not root.is_dir():
        raise BagError(f'{root}: not a bag directory or a folder of bags')
    if _is_bag(root):
        return [root]
    bags = sorted((p for p in root.iterdir() if not p.name.startswith('.') and _is_bag(p)),
                  key=natural_key)
    if not bags:
        raise BagError(f'{root}: no bags (directories with metadata.yaml or *.mcap) found')
    return bags
