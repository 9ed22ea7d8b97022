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
from bip_ros.ros.qos import LATCHED_QOS, SENSOR_QOS
from bip_ros.ros.runtime import StartupError, run

HAND = '/human/right_hand'


class Replayer(Node):
    def __init__(self) -> None:
        super().__init__('replayer')
        self.p = p = declare_params(self, SPEC)
        bag, self.rate, clock = p['bag'], p['rate'], p['publish_clock']
        self.restamp, self.publish_tracking = p['restamp'], p['publish_tracking']
        self.clock_rate, self.start_delay = p['clock_rate_hz'], p['start_delay_s']
        self.autoplay, self.loop, self.frame_id = p['autoplay'], p['loop'], p['frame_id']
        try:
            path = Path(bag) if bag else find_bags(paths.default_bags_dir())[0]
            stream = read_streams(path, [HAND])[HAND]
        except (BagError, IndexError, FileNotFoundError) as exc:
            raise StartupError(f'bag {bag or paths.default_bags_dir()}: '
                               f'{exc or "no bag found"}') from None
        if len(stream.t) < 2:
            raise StartupError(f'{path}: fewer than 2 {HAND} messages')
        if str(clock).lower() not in ('auto', 'true', 'false'):
            raise StartupError(f'parameter publish_clock: auto, true or false, got {clock!r}')
        self.clock_on = (self.rate != 1.0) if clock == 'auto' else str(clock).lower() == 'true'
        self.bag = path
        self.t = stream.t - stream.t[0]
        self.values = stream.values
        self.pub = self.create_publisher(PointStamped, HAND, SENSOR_QOS)
        self.pub_tracking = self.create_publisher(Bool, '/human/tracking', LATCHED_QOS)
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
        period = 1.0 / self.clock_rate
        nxt = time.monotonic()
        while not self._stop.is_set():
            self.pub_clock.publish(Clock(clock=sec_to_stamp(self._sim_now())))
            nxt += period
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
        resp.message = f'playing in {self.start_delay:g} s' if started else 'playing already'
        return resp

    def _play(self) -> None:
        while not self.go.wait(0.05):
            if self._stop.is_set():
                return
        if self._stop.wait(self.start_delay):
            return
        while True:
            if self.publish_tracking:
                self.pub_tracking.publish(Bool(data=True))
            start = time.monotonic()
            for k, (t, v) in enumerate(zip(self.t, self.values)):
                due = start + t / self.rate
                if self._stop.wait(max(due - time.monotonic(), 0.0)):
                    return
                msg = PointStamped()
                msg.header.frame_id = self.frame_id
                msg.header.stamp = sec_to_stamp(self._sim_now() if self.restamp else t)
                msg.point.x, msg.point.y, msg.point.z = (float(x) for x in v)
                self.pub.publish(msg)
                self.sent += 1
            if not self.loop:
                break
        if self.publish_tracking:
            self.pub_tracking.publish(Bool(data=False))
        self.get_logger().info(f'bag finished ({self.sent} samples sent)')
        self.done.set()

    def close(self) -> None:
        self._stop.set()


def main(args=None) -> int:
    return run(Replayer, args)


if __name__ == '__main__':
    raise SystemExit(main())
