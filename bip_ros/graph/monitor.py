"""The monitor: an rclpy node in the launching process (own context, own domain) that records
the graph's topics into :class:`Series` (receive time, header stamp, value) and calls its
services. rclpy is imported when a :class:`Monitor` is built, not on import of this module, so
the analysis (:mod:`bip_ros.graph.analysis`) and its tests stay ROS-free.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np

from bip_ros.io.stamps import parts_to_sec

__all__ = ['Series', 'Monitor']


@dataclass
class Series:
    """One recorded stream: receive times, header stamps and values, index-aligned."""

    rx: list = field(default_factory=list)       # receive time (time.time())
    t: list = field(default_factory=list)        # header stamp (s)
    v: list = field(default_factory=list)


class Monitor:
    """An rclpy node in this process (own context, own domain) recording the graph."""

    def __init__(self, domain_id: int) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PointStamped
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Bool
        from trajectory_msgs.msg import JointTrajectory

        from bip_ros.ros.qos import LATCHED_QOS, OBSERVER_QOS, RELIABLE_QOS, SENSOR_QOS
        self._rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context, domain_id=int(domain_id),
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.node = rclpy.create_node('handshake_monitor', context=self.context)
        self.lock = threading.RLock()
        self.hand, self.phase, self.traj = Series(), Series(), Series()
        self.reference, self.state, self.active = Series(), Series(), Series()
        #: ``bip/interaction`` (a library model): v = (names, probabilities, committed name or
        #: None), see bip_ros.ros.recognition
        self.interaction = Series()
        self.hand_rx: dict[tuple[int, int], float] = {}
        self.latency: list[float] = []
        self.diag: dict[str, dict[str, str]] = {}
        self.names: list[str] | None = None
        n = self.node
        # relative names: the graph's namespace is the monitor's (the default: /)
        n.create_subscription(PointStamped, 'human/right_hand', self._on_hand, SENSOR_QOS)
        n.create_subscription(JointState, 'bip/phase', self._on_phase, RELIABLE_QOS)
        n.create_subscription(JointTrajectory, 'bip/trajectory', self._on_traj, OBSERVER_QOS)
        n.create_subscription(JointState, 'pam/reference', self._on_ref, RELIABLE_QOS)
        n.create_subscription(JointState, 'pam/state', self._on_state, SENSOR_QOS)
        n.create_subscription(Bool, 'bip/active', self._on_active, LATCHED_QOS)
        n.create_subscription(JointState, 'bip/interaction', self._on_interaction, RELIABLE_QOS)
        n.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, RELIABLE_QOS)
        try:                        # the same low-overhead executor as the nodes (common.run)
            from rclpy.experimental import EventsExecutor
            self.executor = EventsExecutor(context=self.context)
        except ImportError:
            self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(n)
        self._stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while not self._stop and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - shutdown races
                if self._stop:
                    break

    @staticmethod
    def _stamp(h) -> float:
        return parts_to_sec(h.stamp.sec, h.stamp.nanosec)

    def _on_hand(self, m) -> None:
        now = time.time()
        with self.lock:
            self.hand.rx.append(now)
            self.hand.t.append(self._stamp(m.header))
            self.hand.v.append((m.point.x, m.point.y, m.point.z))
            self.hand_rx[(m.header.stamp.sec, m.header.stamp.nanosec)] = now

    def _on_phase(self, m) -> None:
        """``bip/phase`` (JointState by joint name) as (phase, velocity, std, velocity std)."""
        from bip_ros.ros.convert import phase_values
        with self.lock:
            self.phase.rx.append(time.time())
            self.phase.t.append(self._stamp(m.header))
            self.phase.v.append(phase_values(m))

    def _on_traj(self, m) -> None:
        now = time.time()
        from bip_ros.ros.convert import point_times
        times = point_times(m)
        pos = np.array([p.positions for p in m.points]) if m.points else np.zeros((0, 0))
        with self.lock:
            self.names = self.names or list(m.joint_names)
            self.traj.rx.append(now)
            self.traj.t.append(self._stamp(m.header))
            self.traj.v.append((times, pos))
            rx = self.hand_rx.get((m.header.stamp.sec, m.header.stamp.nanosec))
            if rx is not None:
                self.latency.append(now - rx)

    def _append_joint_state(self, series: 'Series', m) -> None:
        with self.lock:
            self.names = self.names or list(m.name)
            series.rx.append(time.time())
            series.t.append(self._stamp(m.header))
            series.v.append(np.asarray(m.position))

    def _on_ref(self, m) -> None:
        self._append_joint_state(self.reference, m)

    def _on_state(self, m) -> None:
        self._append_joint_state(self.state, m)

    def _on_active(self, m) -> None:
        with self.lock:
            self.active.rx.append(time.time())
            self.active.v.append(bool(m.data))

    def _on_interaction(self, m) -> None:
        names = list(m.name)
        committed = [n for n, e in zip(names, m.effort) if e == 1.0]
        with self.lock:
            self.interaction.rx.append(time.time())
            self.interaction.t.append(self._stamp(m.header))
            self.interaction.v.append((names, np.asarray(m.position),
                                       committed[0] if committed else None))

    def _on_diag(self, m) -> None:
        with self.lock:
            for st in m.status:
                self.diag[st.name] = {kv.key: kv.value for kv in st.values}

    # -- helpers
    def wait_for(self, cond, timeout_s: float, poll_s: float = 0.05) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                if cond(self):
                    return True
            time.sleep(poll_s)
        return False

    def call(self, service: str, timeout_s: float = 10.0) -> tuple[bool, str]:
        """Call a std_srvs/Trigger service; (success, message), (False, reason) on timeout."""
        from std_srvs.srv import Trigger
        cli = self.node.create_client(Trigger, service)
        try:
            if not cli.wait_for_service(timeout_sec=timeout_s):
                return False, f'{service} not available'
            fut = cli.call_async(Trigger.Request())
            deadline = time.monotonic() + timeout_s
            while not fut.done() and time.monotonic() < deadline:
                time.sleep(0.01)
            if not fut.done():
                return False, f'{service} timed out'
            r = fut.result()
            return bool(r.success), r.message
        finally:
            self.node.destroy_client(cli)

    def clear(self) -> None:
        with self.lock:
            for s in (self.hand, self.phase, self.traj, self.reference, self.state, self.active,
                      self.interaction):
                s.rx.clear(), s.t.clear(), s.v.clear()
            self.hand_rx.clear()
            self.latency.clear()

    def close(self) -> None:
        self._stop = True
        self.thread.join(timeout=2.0)
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            self._rclpy.try_shutdown(context=self.context)
