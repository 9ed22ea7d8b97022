"""``replayer``: plays a bag's ``/human/right_hand`` into the graph.

Samples are sent at their recorded spacing divided by ``rate`` (1.0 = real time) from a thread
with absolute deadlines, after ``start_delay_s``. With ``restamp`` (default) each message is
stamped with the time it is sent; otherwise with the bag's time since its first sample.
With ``autoplay`` false it waits for ``/replayer/start`` (Trigger). ``/human/tracking`` True
is published (latched) first when ``publish_tracking``, and False at the end of the bag.

``publish_clock`` (default: when ``rate`` != 1) publishes ``/clock`` (rosgraph_msgs/Clock) at
``clock_rate_hz``: simulated time starts at the wall-clock time the replay is set up and runs
``rate`` times faster, so nodes started with ``use_sim_time:=true`` see the bag at 1x in their
time. This node keeps the wall clock for pacing (do not give it ``use_sim_time``); the hand
stamps are then simulated time.
"""
from __future__ import annotations

import threading
import time
from pathlib import Path

from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from bip_ros import paths
from bip_ros.io.bags import BagError, find_bags, read_streams
from bip_ros.ros.convert import sec_to_stamp
from bip_ros.params.nodes.replayer import SPEC
from bip_ros.ros.declare import declare_params
from bip_ros.ros.qos import LATCHED_QOS, STATE_REPEAT_S, STREAM_QOS
from bip_ros.ros.runtime import StartupError, run

HAND = 'human/right_hand'         # published (relative: follows the namespace)
BAG_HAND = '/human/right_hand'    # its name in the bag (bip_ros.io.bags.HAND_TOPIC)


class Replayer(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('replayer', **kwargs)
        # the writable parameters are read from self.p where used: a change applies at once
        self.p = p = declare_params(self, SPEC, lambda changed: None)
        bag, self.rate, clock = p['bag'], p['rate'], p['publish_clock']
        self.autoplay = p['autoplay']
        try:
            path = Path(bag) if bag else find_bags(paths.default_bags_dir())[0]
            stream = read_streams(path, [BAG_HAND])[BAG_HAND]
        except (BagError, IndexError, FileNotFoundError) as exc:
            raise StartupError(f'bag {bag or paths.default_bags_dir()}: '
                               f'{exc or "no bag found"}') from None
        if len(stream.t) < 2:
            raise StartupError(f'{path}: fewer than 2 {BAG_HAND} messages')
        if str(clock).lower() not in ('auto', 'true', 'false'):
            raise StartupError(f'parameter publish_clock: auto, true or false, got {clock!r}')
        self.clock_on = (self.rate != 1.0) if clock == 'auto' else str(clock).lower() == 'true'
        self.bag = path
        self.t = stream.t - stream.t[0]
        self.values = stream.values
        self.pub = self.create_publisher(PointStamped, HAND, STREAM_QOS)
        self.pub_tracking = self.create_publisher(Bool, 'human/tracking', LATCHED_QOS)
        self.pub_clock = self.create_publisher(Clock, '/clock', 10) if self.clock_on else None
        self.sent = 0
        self.done = threading.Event()
        self.go = threading.Event()
        if self.autoplay:
            self.go.set()
        self.create_service(Trigger, '~/start', self._srv_start)
        self._stop = threading.Event()
        self.sim_t0 = time.time()
        self.wall_t0 = time.monotonic()
        if self.pub_clock is not None:
            self._clock_thread = threading.Thread(target=self._clock_loop, daemon=True)
            self._clock_thread.start()
        self.get_logger().info(f'replaying {len(self.t)} samples ({self.t[-1]:.1f} s) of {path} '
                               f'at {self.rate:g}x{" with /clock" if self.clock_on else ""}')
        self._thread = threading.Thread(target=self._play, daemon=True)
        self._thread.start()

    def _sim_now(self) -> float:
        if self.clock_on:
            return self.sim_t0 + (time.monotonic() - self.wall_t0) * self.rate
        return time.time()

    def _clock_loop(self) -> None:
        nxt = time.monotonic()
        while not self._stop.is_set():
            self.pub_clock.publish(Clock(clock=sec_to_stamp(self._sim_now())))
            nxt += 1.0 / float(self.p['clock_rate_hz'])
            self._stop.wait(max(nxt - time.monotonic(), 0.0))

    def _srv_start(self, req, resp):
        if self.done.is_set():                    # finished: play the bag once more
            self.done.clear()
            self.go.clear()
            self._thread = threading.Thread(target=self._play, daemon=True)
            self._thread.start()
        started = not self.go.is_set()
        self.go.set()
        resp.success = started
        resp.message = f'playing in {self.p["start_delay_s"]:g} s' if started else \
            'playing already'
        return resp

    def _play(self) -> None:
        while not self.go.wait(0.05):
            if self._stop.is_set():
                return
        if self._stop.wait(float(self.p['start_delay_s'])):
            return
        p = self.p
        while True:
            if p['publish_tracking']:
                self.pub_tracking.publish(Bool(data=True))
            start = sent = time.monotonic()
            for k, (t, v) in enumerate(zip(self.t, self.values)):
                due = start + t / self.rate
                if self._stop.wait(max(due - time.monotonic(), 0.0)):
                    return
                if p['publish_tracking'] and time.monotonic() - sent >= STATE_REPEAT_S:
                    sent = time.monotonic()          # the state again, for late subscribers
                    self.pub_tracking.publish(Bool(data=True))
                msg = PointStamped()
                msg.header.frame_id = p['frame_id']
                msg.header.stamp = sec_to_stamp(self._sim_now() if p['restamp'] else t)
                msg.point.x, msg.point.y, msg.point.z = (float(x) for x in v)
                self.pub.publish(msg)
                self.sent += 1
            if not p['loop']:
                break
        if p['publish_tracking']:
            self.pub_tracking.publish(Bool(data=False))
        self.get_logger().info(f'bag finished ({self.sent} samples sent)')
        self.done.set()

    def close(self) -> None:
        self._stop.set()


def main(args=None) -> int:
    return run(Replayer, args)


if __name__ == '__main__':
    raise SystemExit(main())
