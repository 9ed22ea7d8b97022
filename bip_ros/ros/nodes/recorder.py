"""``recorder``: one rosbag2 (MCAP, metadata v9) per demonstration.

``/recorder/start`` opens ``<out_dir>/<prefix>_<NNN>`` (the next free number; existing bags
are never reopened or touched) and records ``topics`` with raw subscriptions: the exact CDR
bytes are written as they arrive, log time = receive time on the node clock. Relative topic
names (the default) follow the node's namespace; in the bag they are stored as
``/<name>`` (``/human/right_hand`` for ``/arm1/human/right_hand`` too), so bags read the same
whatever the namespace. Subscriptions are volatile (any publisher matches), reliable for the
command and state topics, best effort for the sensor streams. ``/recorder/stop``
closes the bag (metadata.yaml written). ``custom_data`` holds ``participant``,
``trajectory_id``, ``repetition`` and ``speed`` (parameters, settable between demonstrations).

The MCAP file is written in small chunks that are flushed to the OS when closed
(``chunk_size``), so a recorder killed mid-demonstration leaves a bag that
``bip_ros.io.bags.read_recording`` recovers up to its last complete chunk, and that
``bip-ros bags repair`` makes whole again (index and metadata.yaml).

A write error (disk full, I/O error) closes the bag with what it has (its metadata written
where the disk still allows; else ``bip-ros bags repair`` does it), reports ERROR in
``/diagnostics`` and refuses ``~/start`` until ``out_dir`` has ``min_free_bytes`` free again.
A gap in a topic (an inter-arrival time above ``gap_periods`` x its typical period, the median
interval over the whole bag: ``bip_ros.io.bags.info.find_gaps``, what ``bip-ros bags info``
finds; e.g. a stalled process) is counted: in ``/diagnostics`` and in the bag's ``custom_data``
(``bip_ros.gaps``: total; ``bip_ros.gaps.<topic>``: count and longest gap).
"""
from __future__ import annotations

import re
import shutil
from functools import partial
from pathlib import Path

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from bip_ros.io.bags import ChunkedBagWriter, offered_qos
from bip_ros.io.bags.info import ArrivalGaps
from bip_ros.params.nodes.recorder import CUSTOM_FIELDS, SPEC
from bip_ros.ros.declare import declare_params
from bip_ros.ros.diagnostics import Diagnostics
from bip_ros.ros.inputs import InputSet
from bip_ros.ros.runtime import StartupError, run

KNOWN_TYPES = {
    'human/right_hand': 'geometry_msgs/msg/PointStamped',
    'human/tracking': 'std_msgs/msg/Bool',
    'pam/reference': 'sensor_msgs/msg/JointState',
    'pam/state': 'sensor_msgs/msg/JointState',
    'pam/valve_command': 'sensor_msgs/msg/JointState',
    'bip/trajectory': 'trajectory_msgs/msg/JointTrajectory',
    'bip/phase': 'sensor_msgs/msg/JointState',
    'bip/phase_array': 'std_msgs/msg/Float64MultiArray',      # deprecated layout
    'bip/active': 'std_msgs/msg/Bool',
}
RELIABLE_TOPICS = {'pam/reference', 'bip/trajectory', 'bip/phase', 'bip/phase_array',
                   'bip/active', 'pam/valve_command',
                   'human/tracking'}


def _known(topic: str) -> str:
    """The key of ``topic`` in KNOWN_TYPES / RELIABLE_TOPICS (absolute or relative)."""
    return topic.lstrip('/')


def bag_topic(topic: str) -> str:
    """The name a subscribed topic gets in the bag: ``/`` + the name as configured."""
    return '/' + topic.lstrip('/')


def _msg_class(typename: str):
    pkg, _, name = typename.split('/')
    mod = __import__(f'{pkg}.msg', fromlist=[name])
    return getattr(mod, name)


class Recorder(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('recorder', **kwargs)
        self.p = p = declare_params(self, SPEC)
        self.out_dir, self.prefix = Path(p['out_dir']), p['prefix']
        self.topics, types = list(p['topics']), list(p['types'])
        self.chunk_size = p['chunk_size']
        self.min_free = int(p['min_free_bytes'])
        self.write_error = ''           # the last write error; ~/start refused while set
        self.gaps = {t: ArrivalGaps(p['gap_periods']) for t in self.topics}
        self._gaps_logged = 0             # gaps already logged in this bag
        if not re.fullmatch(r'[A-Za-z0-9_.-]+', self.prefix):
            raise StartupError(f'parameter prefix: letters, digits, _ . - only, got {self.prefix!r}')
        if types == [''] or not types:
            missing = [t for t in self.topics if _known(t) not in KNOWN_TYPES]
            if missing:
                raise StartupError(f'parameter types: needed for {", ".join(missing)}')
            types = [KNOWN_TYPES[_known(t)] for t in self.topics]
        if len(types) != len(self.topics):
            raise StartupError(f'parameter types: {len(types)} entries for {len(self.topics)} '
                               'topics')
        self.types = types
        self.writer: ChunkedBagWriter | None = None
        self.conns: dict = {}
        self.current: Path | None = None
        self.bags_written = 0
        self.messages = 0
        self.inputs = InputSet(self)
        for topic, typename in zip(self.topics, self.types):
            try:
                cls = _msg_class(typename)
            except (ImportError, AttributeError, ValueError):
                raise StartupError(f'topic {topic}: unknown message type {typename!r}') from None
            qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE
                             if _known(topic) in RELIABLE_TOPICS else ReliabilityPolicy.BEST_EFFORT,
                             history=HistoryPolicy.KEEP_LAST, depth=200,
                             durability=DurabilityPolicy.VOLATILE)
            self.inputs.subscribe(cls, topic, qos, deliver=partial(self._on_raw, topic), raw=True)
        self.create_service(Trigger, '~/start', self._srv_start)
        self.create_service(Trigger, '~/stop', self._srv_stop)
        self.diag = Diagnostics(self)
        self.diag.add('recorder', self._diag)
        self.diag.add_inputs(self.inputs)

    def _next_bag(self) -> Path:
        self.out_dir.mkdir(parents=True, exist_ok=True)
        used = [int(m.group(1)) for p in self.out_dir.iterdir()
                if (m := re.fullmatch(re.escape(self.prefix) + r'_(\d+)', p.name))]
        return self.out_dir / f'{self.prefix}_{(max(used) + 1) if used else 1:03d}'

    def _diag(self):
        vals = {'bag': str(self.current or ''), 'messages': self.messages,
                'bags_written': self.bags_written, 'write_error': self.write_error or 'none',
                **{f'gaps {t}': g.text() for t, g in self.gaps.items()}}
        if self.write_error:
            return Diagnostics.ERROR, f'write error: {self.write_error}', vals
        n_gaps = sum(g.count for g in self.gaps.values())
        if self.writer and n_gaps > self._gaps_logged:
            self._gaps_logged = n_gaps
            self.get_logger().warning(f'{n_gaps} gap(s) in this bag: ' + ', '.join(
                f'{t} {g.text()}' for t, g in self.gaps.items() if g.count))
        state = 'recording' if self.writer else 'idle'
        if n_gaps and self.writer:
            return Diagnostics.WARN, f'{state}: {n_gaps} gap(s) in this bag', vals
        return Diagnostics.OK, state, vals

    def _free_space_problem(self) -> str | None:
        """Why a bag cannot start now (too little free space in out_dir), or None."""
        try:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            free = shutil.disk_usage(self.out_dir).free
        except OSError as exc:
            return f'{self.out_dir}: {exc.strerror or exc}'
        if free < self.min_free:
            return f'{self.out_dir}: {free} bytes free < min_free_bytes {self.min_free}'
        return None

    def _srv_start(self, req, resp):
        if self.writer is not None:
            resp.success, resp.message = False, f'recording {self.current} already'
            return resp
        problem = self._free_space_problem()
        if problem:
            why = f'; after write error: {self.write_error}' if self.write_error else ''
            resp.success, resp.message = False, f'refused: {problem}{why}'
            self.get_logger().error(resp.message)
            return resp
        self.write_error = ''           # space is back
        path = self._next_bag()
        custom = {k: str(self.p[k]) for k in CUSTOM_FIELDS}
        try:
            writer = ChunkedBagWriter(path, custom, int(self.chunk_size), flush=True).open()
            self.conns = {t: writer.add_connection(bag_topic(t), ty,
                                                   offered_qos(_known(t) in RELIABLE_TOPICS, 10))
                          for t, ty in zip(self.topics, self.types)}
        except Exception as exc:  # noqa: BLE001 - report in one line
            resp.success, resp.message = False, f'{path}: {exc}'
            return resp
        self.writer, self.current, self.messages = writer, path, 0
        for g in self.gaps.values():
            g.reset()
        self._gaps_logged = 0
        self.get_logger().info(f'recording {path}')
        resp.success, resp.message = True, str(path)
        return resp

    def _on_raw(self, topic: str, raw: bytes) -> None:
        if self.writer is None:
            return
        ns = self.get_clock().now().nanoseconds
        self.gaps[topic].arrive(ns)
        try:
            self.writer.write(self.conns[topic], ns, raw)
        except Exception as exc:  # noqa: BLE001 - disk full, I/O error: stop, keep the bag
            self._write_failed(exc)
            return
        self.messages += 1

    def _write_failed(self, exc: BaseException) -> None:
        """Close the bag with what it has, report ERROR, refuse new bags until space is back."""
        why = getattr(exc, 'strerror', None) or str(exc) or type(exc).__name__
        self.write_error = f'{self.current}: {why}'
        self.get_logger().error(f'write error: {self.write_error}; closing the bag with '
                                f'{self.messages} messages')
        try:
            self._close()
        except Exception as close_exc:  # noqa: BLE001 - the disk may refuse the summary too
            self.write_error += (f'; closing failed too ({close_exc}): run `bip-ros bags '
                                 f'repair {self.current}` once space is back')
            self.get_logger().error(self.write_error)

    def _srv_stop(self, req, resp):
        if self.writer is None:
            resp.success, resp.message = False, 'not recording'
            return resp
        path = self._close()
        resp.success, resp.message = True, f'{path} ({self.messages} messages)'
        return resp

    def _close(self) -> Path | None:
        writer, path = self.writer, self.current
        self.writer = None
        if writer is not None:
            gaps = {t: g for t, g in self.gaps.items()}
            writer.set_custom_data('bip_ros.gaps', str(sum(g.count for g in gaps.values())))
            for topic, g in gaps.items():
                writer.set_custom_data(f'bip_ros.gaps.{topic}', g.text())
            writer.close()
            self.bags_written += 1
            self.get_logger().info(f'closed {path} ({self.messages} messages)')
        return path

    def close(self) -> None:
        """Called by run() at exit: a clean shutdown closes the current bag."""
        self._close()


def main(args=None) -> int:
    return run(Recorder, args)


if __name__ == '__main__':
    raise SystemExit(main())
