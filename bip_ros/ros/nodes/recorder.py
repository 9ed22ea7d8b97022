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
``bip_ros.io.bags.read_recording`` recovers up to its last complete chunk.
"""
from __future__ import annotations

import re
from functools import partial
from pathlib import Path

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from bip_ros.io.bags import ChunkedBagWriter, offered_qos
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
        self.diag.add('recorder', lambda: (Diagnostics.OK, 'recording' if self.writer else 'idle',
                                           {'bag': str(self.current or ''),
                                            'messages': self.messages,
                                            'bags_written': self.bags_written}))
        self.diag.add_inputs(self.inputs)

    def _next_bag(self) -> Path:
        self.out_dir.mkdir(parents=True, exist_ok=True)
        used = [int(m.group(1)) for p in self.out_dir.iterdir()
                if (m := re.fullmatch(re.escape(self.prefix) + r'_(\d+)', p.name))]
        return self.out_dir / f'{self.prefix}_{(max(used) + 1) if used else 1:03d}'

    def _srv_start(self, req, resp):
        if self.writer is not None:
            resp.success, resp.message = False, f'recording {self.current} already'
            return resp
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
        self.get_logger().info(f'recording {path}')
        resp.success, resp.message = True, str(path)
        return resp

    def _on_raw(self, topic: str, raw: bytes) -> None:
        if self.writer is None:
            return
        self.writer.write(self.conns[topic], self.get_clock().now().nanoseconds, raw)
        self.messages += 1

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
