"""Writing bags: :class:`ChunkedBagWriter` (rosbag2 metadata v9, MCAP, small chunks) and
:func:`write_recording` (a :class:`~bip_ros.io.recording.Recording` as a demonstration bag,
written into a hidden sibling directory and renamed onto its name only once complete, so a crash
never leaves a half-written bag under the name asked for; ``recording.info`` goes into the
metadata ``custom_data``)."""
from __future__ import annotations

import os
import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..recording import Recording
from ..stamps import ns_to_parts, sec_to_ns_array
from .errors import BagError, one_line
from .qos import offered_qos
from .schema import (HAND_TOPIC, JOINT_STATE, POINT_STAMPED, REFERENCE_TOPIC, START_TIME_KEY,
                     STATE_TOPIC, typestore)
from bip_ros.io.durable import fsync_dir

__all__ = ['DEFAULT_CHUNK_SIZE', 'ChunkedBagWriter', 'write_recording']

#: MCAP chunk size used by :func:`write_recording`: small enough that a bag cut off mid-write loses
#: little, large enough not to cost throughput.
DEFAULT_CHUNK_SIZE = 64 * 1024

#: one stream to write: (topic, message type, stamps ns (N,), values (N, d), offered QoS)
_Stream = tuple[str, str, np.ndarray, np.ndarray, object]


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
        qos = qos if qos is not None else offered_qos(False, 5)
        return self._writer.add_connection(topic, msgtype, typestore=typestore(),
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

    def set_custom_data(self, key: str, value: str) -> None:
        """Set a ``custom_data`` entry (written into the metadata on :meth:`close`)."""
        self._writer.set_custom_data(str(key), str(value))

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
    _check_target(final, recording, chunk_size)
    if start_time_ns is None:
        start_time_ns = time.time_ns()
    start_time_ns = int(start_time_ns)
    names = [str(n) for n in recording.muscle_names]
    streams = _streams(recording, start_time_ns, hand_topic, reference_topic, state_topic)
    if len({s[0] for s in streams}) != 3:
        raise BagError(f'{final}: the three topic names must differ')
    serialize = _serializer(frame_id, names)
    _write_staged(final, streams, serialize, _custom_data(recording, start_time_ns), chunk_size)
    return final


def _check_target(final: Path, recording: Recording, chunk_size: int) -> None:
    """Refuse an existing bag, a non-Recording and a bad chunk size before writing anything."""
    if final.exists() or final.is_symlink():
        raise BagError(f'{final} exists already; not overwriting a bag')
    if not isinstance(recording, Recording):
        raise BagError(f'{final}: expected a Recording, got {type(recording).__name__}')
    if int(chunk_size) < 1:
        raise BagError(f'{final}: chunk_size must be positive, got {chunk_size}')


def _streams(recording: Recording, start_time_ns: int, hand_topic: str, reference_topic: str,
             state_topic: str) -> list[_Stream]:
    """The three demonstration streams with absolute stamps and their offered QoS."""
    return [
        (hand_topic, POINT_STAMPED, _to_ns(recording.hand_t, start_time_ns, 'hand'),
         recording.hand, offered_qos(False, 5)),
        (reference_topic, JOINT_STATE,
         _to_ns(recording.reference_t, start_time_ns, 'reference'), recording.reference,
         offered_qos(True, 10)),
        (state_topic, JOINT_STATE, _to_ns(recording.state_t, start_time_ns, 'state'),
         recording.state, offered_qos(False, 5)),
    ]


def _serializer(frame_id: str, names: list[str]) -> Callable[[int, int, np.ndarray], bytes]:
    """``serialize(kind, ns, row)``: CDR bytes of a PointStamped (kind 0) or a JointState."""
    ts = typestore()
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

    return serialize


def _custom_data(recording: Recording, start_time_ns: int) -> dict[str, str]:
    """``recording.info`` (strings already) with :data:`START_TIME_KEY` added."""
    custom = {str(k): str(v) for k, v in recording.info.items()}
    custom[START_TIME_KEY] = str(start_time_ns)
    return custom


def _interleave(streams: list[_Stream]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(kinds, idx, stamps, order)``: every message's stream and row, in log-time order."""
    # interleave the three streams in log-time order, as a recorder would
    kinds = np.concatenate([np.full(len(s[2]), i) for i, s in enumerate(streams)])
    idx = np.concatenate([np.arange(len(s[2])) for s in streams])
    stamps = np.concatenate([s[2] for s in streams])
    order = np.argsort(stamps, kind='stable')
    return kinds, idx, stamps, order


def _write_staged(final: Path, streams: list[_Stream], serialize: Callable,
                  custom: dict[str, str], chunk_size: int) -> None:
    """Write the bag into a hidden staging directory beside ``final``, then rename it on."""
    kinds, idx, stamps, order = _interleave(streams)

    final.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f'.{final.name}.', suffix='.partial', dir=final.parent))
    tmp_bag = stage / final.name
    try:
        with ChunkedBagWriter(tmp_bag, custom, chunk_size) as writer:
            conns = [writer.add_connection(topic, msgtype, qos)
                     for topic, msgtype, _, _, qos in streams]
            for j in order:
                kind, i = int(kinds[j]), int(idx[j])
                ns = int(stamps[j])
                writer.write(conns[kind], ns, serialize(kind, ns, streams[kind][3][i]))
        _commit(tmp_bag, final)
    except BagError:
        raise
    except Exception as exc:
        raise BagError(f'{final}: writing failed: {one_line(exc)}') from exc
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _commit(tmp_bag: Path, final: Path) -> None:
    """fsync the staged files, rename the bag onto ``final``, fsync the parent directory."""
    for path in tmp_bag.iterdir():
        with open(path, 'rb') as fh:
            os.fsync(fh.fileno())
    if final.exists() or final.is_symlink():
        raise BagError(f'{final} appeared while writing; not overwriting a bag')
    os.rename(tmp_bag, final)
    fsync_dir(final.parent)
