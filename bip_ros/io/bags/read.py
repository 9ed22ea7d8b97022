"""Reading bags: a demonstration bag into a :class:`~bip_ros.io.recording.Recording`
(:func:`read_recording`), any bag's position/pressure topics into :class:`Stream` s
(:func:`read_streams`), one demonstration as a resampled array (:func:`load_demonstration`), and
finding the bags in a folder (:func:`find_bags`).

Reading goes through ``rosbags`` first; a bag it cannot open is recovered up to its last
complete chunk (:mod:`bip_ros.io.bags.recover`) with a :class:`BagRecoveryWarning`. Anything
that cannot be read raises :class:`BagError` naming the bag or the file; no other exception
escapes the public functions for damaged input.
"""
from __future__ import annotations

import warnings
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from ...paths import natural_key
from ..recording import Recording
from ..stamps import ns_to_sec_array, parts_to_ns
from ..timeseries import ResampleError, resample
from .errors import BagError, BagRecoveryWarning, one_line
from .raw import RawBag, custom_data, read_metadata_yaml
from .recover import recover_with_mcap
from .schema import (HAND_DOF_NAMES, HAND_TOPIC, JOINT_STATE, POINT_STAMPED, REFERENCE_TOPIC,
                     START_TIME_KEY, STATE_TOPIC, SUPPORTED_TYPES, Stream, typestore)

__all__ = ['read_recording', 'read_streams', 'read_raw', 'decode_topic', 'load_demonstration', 'find_bags']


def _read_with_rosbags(bag: Path, topics: Sequence[str] | None) -> RawBag:
    """``topics``' (None: every topic's) raw messages of an intact bag (raises whatever rosbags
    raises otherwise)."""
    from rosbags.rosbag2 import Reader

    messages: dict[str, list[tuple[int, bytes]]] = {t: [] for t in topics or ()}
    types: dict[str, str] = {}
    with Reader(bag) as reader:
        if topics is None:
            messages = {c.topic: [] for c in reader.connections}
        conns = [c for c in reader.connections if c.topic in messages]
        for conn in conns:
            if types.setdefault(conn.topic, conn.msgtype) != conn.msgtype:
                raise BagError(f'{bag}: topic {conn.topic} has two message types '
                               f'({types[conn.topic]}, {conn.msgtype})')
        if conns:
            for conn, stamp, raw in reader.messages(connections=conns):
                messages[conn.topic].append((stamp, bytes(raw)))
    return RawBag(messages, types, custom_data(read_metadata_yaml(bag)), False, str(bag))


def _read_raw(bag_dir, topics: Sequence[str] | None) -> RawBag:
    """``topics``' (None: every topic's) raw messages: through rosbags, else recovered (with a
    warning) via mcap."""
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
        reason = one_line(exc)
    try:
        raw = recover_with_mcap(bag, topics)
    except BagError as exc:
        raise BagError(f'{exc}; rosbags: {reason}') from None
    except Exception as exc:  # pragma: no cover - defensive: never a traceback
        raise BagError(f'{bag}: unreadable ({one_line(exc)}); rosbags: {reason}') from None
    warnings.warn(f'{bag}: damaged bag read up to its last complete chunk ({reason})',
                  BagRecoveryWarning, stacklevel=3)
    return raw


def read_raw(bag_dir, topics: Sequence[str] | None = None) -> RawBag:
    """The raw (undecoded) messages of ``topics`` (None: every topic) of a bag; a damaged bag is
    recovered up to its last complete chunk with a :class:`BagRecoveryWarning`.

    Raises:
        BagError: missing, not a directory, or unreadable.
    """
    return _read_raw(bag_dir, None if topics is None else list(topics))


def _decode(raw: RawBag, topic: str) -> tuple[np.ndarray, np.ndarray, list[str]]:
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
    ts = typestore()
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
            raise BagError(f'{raw.source}: topic {topic} message {k}: {one_line(exc)}') from None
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


def decode_topic(raw: RawBag, topic: str) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """One topic of a :class:`RawBag` (PointStamped, PoseStamped position or JointState
    position) as ``(header stamps ns (N,), values (N, d), names)``.

    Raises:
        BagError: the topic is missing, empty, of another type, or undecodable.
    """
    return _decode(raw, topic)


def _origin_ns(raw: RawBag, stamps: Iterable[np.ndarray]) -> int:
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
    except ResampleError as exc:
        raise BagError(f'{raw.source}: {exc}') from None
    data = np.hstack([out[observed_topic], out[controlled_topic]])
    info = {k: v for k, v in raw.custom_data.items() if k != START_TIME_KEY}
    return data, HAND_DOF_NAMES + list(ctl_names), info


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
