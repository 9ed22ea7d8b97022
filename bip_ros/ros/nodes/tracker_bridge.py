"""tracker_bridge: one hand tracker input -> /human/right_hand (PointStamped, base_link, 30 Hz).

Input (parameter ``input``):

- ``point``: geometry_msgs/PointStamped on ``input_topic`` (default ``/tracker/point``);
- ``pose``: geometry_msgs/PoseStamped (default ``/tracker/pose``), its position;
- ``markers``: visualization_msgs/MarkerArray from the Azure Kinect ROS driver's body tracking
  (default ``/body_tracking_data``): marker ``id = body_id * 100 + joint``; ``joint_index``
  (default 15 = K4ABT_JOINT_HAND_RIGHT) picks the joint, ``body_selection`` the body
  (``nearest`` to the robot base after the transform, ``first`` = lowest id, ``id`` =
  ``body_id``);
- ``udp``: datagrams on ``udp_host:udp_port``, ASCII ``t x y z`` or 32 bytes ``<dddd``
  (docs/TRACKER_UDP.md), read by a socket thread.

With ``input_frame_id`` set, point/pose/marker inputs stamped in another (non-empty) frame are
dropped (the static transform is for that one sensor frame). Every sample goes through a static
transform (``axes`` permutation/sign, then ``rpy`` and
``translation``, :class:`bip_ros.io.tracker.StaticTransform`), a sanity check (finite, within
``max_distance_m`` of the base), then optional smoothing (``exponential`` or ``one_euro``).
A 30 Hz timer publishes the latest (``hold``) or interpolated (``linear``) sample, stamped
with the tick time. No valid sample for ``timeout_s``: ``/human/tracking`` False (latched) and no
hand samples until data returns (then True again).
"""
from __future__ import annotations

import math
import socket
import threading
import time

import numpy as np
from geometry_msgs.msg import PointStamped, PoseStamped
from rclpy.node import Node
from std_msgs.msg import Bool
from visualization_msgs.msg import MarkerArray

from bip_ros.control.validation import StampChecker, ValidationError
from bip_ros.io.tracker import (ExponentialSmoother, OneEuroFilter, Resampler, StaticTransform,
                                parse_udp, select_body)
from bip_ros.params.nodes.tracker_bridge import SPEC
from bip_ros.ros.convert import now_sec, stamp_to_sec
from bip_ros.ros.declare import declare_params
from bip_ros.ros.diagnostics import Diagnostics, RateMeter
from bip_ros.ros.inputs import DropLog, GuardedInput, InputSet
from bip_ros.ros.qos import LATCHED_QOS, SENSOR_QOS, STATE_REPEAT_S, STREAM_QOS
from bip_ros.ros.runtime import StartupError, run

DEFAULT_TOPICS = {'point': 'tracker/point', 'pose': 'tracker/pose',
                  'markers': 'body_tracking_data', 'udp': ''}


class TrackerBridge(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('tracker_bridge', **kwargs)
        self.p = p = declare_params(self, SPEC, self._apply_params)
        self.input = p['input']
        topic = p['input_topic'] or DEFAULT_TOPICS[self.input]
        self.rate_hz, self.frame_id = p['rate_hz'], p['frame_id']
        self.input_frame_id = p['input_frame_id']
        try:
            self.transform = StaticTransform(p['translation'], p['rpy'], p['axes'])
        except ValueError as exc:
            raise StartupError(f'static transform: {exc}') from None
        self.joint_index = p['joint_index']
        self.body_selection, self.body_id = p['body_selection'], p['body_id']
        host, port = p['udp_host'], p['udp_port']
        try:
            self.resampler = Resampler(p['resample'], p['interp_delay_s'])
        except ValueError as exc:
            raise StartupError(f"parameter 'resample': {exc}") from None
        smoothing = p['smoothing']
        self.filter = {'none': None,
                       'exponential': ExponentialSmoother(p['smoothing_tau_s']),
                       'one_euro': OneEuroFilter(p['one_euro_min_cutoff'], p['one_euro_beta'],
                                                 p['one_euro_d_cutoff'])}[smoothing]
        self.timeout_s, self.max_distance_m = p['timeout_s'], p['max_distance_m']
        max_rate, max_future, max_age = (p['max_input_rate_hz'], p['max_future_s'],
                                         p['max_age_s'])
        period = p['diagnostics_period_s']

        self._lock = threading.Lock()
        self.drops = DropLog(self)
        self.inputs = InputSet(self, self.drops)
        self._stamps = StampChecker(max_future, max_age)
        self._udp_last_t: float | None = None
        self._last_rx: float | None = None      # monotonic arrival of the last valid sample
        self.tracking: bool | None = None
        self._tracking_sent = 0.0          # monotonic time human/tracking was last sent
        self.published = 0
        self.rate = RateMeter(60)
        self.sample_input = self._subscribe(topic, max_rate)
        self.hand_pub = self.create_publisher(PointStamped, 'human/right_hand', STREAM_QOS)
        self.tracking_pub = self.create_publisher(Bool, 'human/tracking', LATCHED_QOS)
        self._set_tracking(False)
        self._sock = None
        self._stop = threading.Event()
        if self.input == 'udp':
            try:
                self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                self._sock.bind((host, port))
                self._sock.settimeout(0.1)
            except OSError as exc:
                raise StartupError(f'udp: cannot bind {host}:{port} ({exc})') from None
            self.udp_port = self._sock.getsockname()[1]
            self._thread = threading.Thread(target=self._udp_loop, name='tracker-udp',
                                            daemon=True)
            self._thread.start()
        self.timer = self.create_timer(1.0 / self.rate_hz, self._tick)
        self._last_tick: float | None = None
        self.diagnostics = Diagnostics(self, period)
        self.diagnostics.add('hand', self._diag)
        self.diagnostics.add_inputs(self.inputs)
        where = f'udp {host}:{self.udp_port}' if self._sock else topic
        self.get_logger().info(f'tracker_bridge: input {self.input} from {where}')

    def _apply_params(self, changed: dict) -> None:
        """body_selection, body_id, timeout_s, max_distance_m: used from the next sample."""
        for name, value in changed.items():
            setattr(self, name, value)

    # ------------------------------------------------------------------ inputs
    def _subscribe(self, topic: str, max_rate: float) -> GuardedInput:
        """The one input: a subscription to ``topic`` or, for ``udp``, the socket thread's."""
        guard = {'max_rate_hz': max_rate, 'burst': 10, 'flood_text': 'above max_input_rate_hz'}
        if self.input == 'udp':
            return self.inputs.add('udp', self._check_udp, self._take_sample, **guard)
        msg_type, check = {'point': (PointStamped, self._check_point),
                           'pose': (PoseStamped, self._check_pose),
                           'markers': (MarkerArray, self._check_markers)}[self.input]
        return self.inputs.subscribe(msg_type, topic, SENSOR_QOS, validate=check,
                                     deliver=self._take_sample, **guard)

    @property
    def samples_in(self) -> int:
        """Valid samples taken from the input so far."""
        return self.sample_input.accepted

    def _check_sample(self, xyz_sensor, stamp: float | None,
                      transform_done: bool = False) -> np.ndarray:
        """One sample in the robot frame (m), or ValidationError."""
        p = np.asarray(xyz_sensor, dtype=float).reshape(-1)
        if p.size != 3 or not np.all(np.isfinite(p)):
            raise ValidationError('nonfinite', 'position is not 3 finite numbers')
        if stamp is not None:
            self._stamps.check(stamp, now_sec(self))
        out = p if transform_done else self.transform.apply(p)
        with np.errstate(over='ignore'):      # 1e300 -> inf -> dropped as range
            dist = float(np.linalg.norm(out))
        if dist > self.max_distance_m:
            raise ValidationError('range', f'{dist:.2f} m from the base > max_distance_m '
                                  f'{self.max_distance_m}')
        return out

    def _take_sample(self, out: np.ndarray) -> None:
        now = time.monotonic()
        with self._lock:
            self.resampler.add(now, out)
            self._last_rx = now

    def _wrong_frame(self, frame: str) -> bool:
        return bool(frame and self.input_frame_id and frame != self.input_frame_id)

    def _check_frame(self, frame: str) -> None:
        if self._wrong_frame(frame):
            raise ValidationError('frame', f'frame {frame!r}, expected {self.input_frame_id!r}')

    def _check_point(self, msg: PointStamped) -> np.ndarray:
        self._check_frame(msg.header.frame_id)
        return self._check_sample((msg.point.x, msg.point.y, msg.point.z),
                                  stamp_to_sec(msg.header.stamp))

    def _check_pose(self, msg: PoseStamped) -> np.ndarray:
        self._check_frame(msg.header.frame_id)
        q = msg.pose.position
        return self._check_sample((q.x, q.y, q.z), stamp_to_sec(msg.header.stamp))

    def _check_markers(self, msg: MarkerArray) -> np.ndarray:
        points, stamps = {}, {}
        skipped: dict[str, str] = {}        # reason -> an example, when no body is left
        for mk in msg.markers:
            if mk.id < 0 or mk.id % 100 != self.joint_index:
                continue
            if self._wrong_frame(mk.header.frame_id):
                skipped.setdefault('frame', mk.header.frame_id)
                continue
            q = mk.pose.position
            p = np.array([q.x, q.y, q.z], dtype=float)
            if np.all(np.isfinite(p)):
                points[mk.id // 100] = self.transform.apply(p)
                stamps[mk.id // 100] = stamp_to_sec(mk.header.stamp)
            else:
                skipped.setdefault('nonfinite', 'position is not 3 finite numbers')
        if not points and 'frame' in skipped:
            self._check_frame(skipped['frame'])
        if not points and 'nonfinite' in skipped:
            raise ValidationError('nonfinite', skipped['nonfinite'])
        try:
            body = select_body(points, self.body_selection, int(self.body_id))
        except ValueError as exc:
            raise ValidationError('config', str(exc)) from None
        if body is None:
            raise ValidationError('no_body', f'no body with joint {self.joint_index}'
                                  + (f' and id {self.body_id}' if self.body_selection == 'id'
                                     else ''))
        return self._check_sample(points[body], stamps[body], transform_done=True)

    def _check_udp(self, data: bytes) -> np.ndarray:
        try:
            t, xyz = parse_udp(data)
        except ValueError as exc:
            raise ValidationError('format', str(exc)) from None
        last = self._udp_last_t
        if last is not None and t <= last:
            raise ValidationError('out_of_order' if t < last else 'duplicate',
                                  f'sender time {t:.6f} not after {last:.6f}')
        self._udp_last_t = t
        return self._check_sample(xyz, None)

    def _udp_loop(self) -> None:
        while not self._stop.is_set():
            try:
                data, _ = self._sock.recvfrom(4096)
            except socket.timeout:
                continue
            except OSError:
                if self._stop.is_set():
                    return
                time.sleep(0.05)
                continue
            self.sample_input(data)

    # ------------------------------------------------------------------ output
    def _set_tracking(self, ok: bool) -> None:
        if ok != self.tracking:
            self.tracking = ok
            self._tracking_sent = time.monotonic()
            self.tracking_pub.publish(Bool(data=ok))
            if not ok and self.samples_in:
                self.get_logger().warning('hand tracking lost')

    def _tick(self) -> None:
        now = time.monotonic()
        if self.tracking is not None and now - self._tracking_sent >= STATE_REPEAT_S:
            self._tracking_sent = now            # the state again, for late subscribers
            self.tracking_pub.publish(Bool(data=self.tracking))
        dt = (1.0 / self.rate_hz) if self._last_tick is None else now - self._last_tick
        self._last_tick = now
        with self._lock:
            fresh = self._last_rx is not None and now - self._last_rx <= self.timeout_s
            p = self.resampler.value(now) if fresh else None
            if not fresh and self._last_rx is not None:
                self.resampler.reset()
                self._last_rx = None
                if self.filter is not None:
                    self.filter.reset()
        if p is None:
            self._set_tracking(False)
            return
        if self.filter is not None:
            p = self.filter(p, dt)
        self._set_tracking(True)
        msg = PointStamped()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.frame_id
        msg.point.x, msg.point.y, msg.point.z = (float(v) for v in p)
        self.hand_pub.publish(msg)
        self.published += 1
        self.rate.tick(now)

    def _diag(self):
        age = math.inf if self._last_rx is None else time.monotonic() - self._last_rx
        vals = {'input': self.input, 'tracking': self.tracking, 'rate_hz': self.rate.rate(),
                'published': self.published, 'sample_age_s': age}
        return (Diagnostics.OK if self.tracking else Diagnostics.WARN,
                'tracking' if self.tracking else 'no hand', vals)

    def close(self) -> None:
        self._stop.set()
        if self._sock is not None:
            self._thread.join(0.5)
            self._sock.close()


def main(args=None) -> int:
    return run(TrackerBridge, args)


if __name__ == '__main__':
    raise SystemExit(main())
