"""Shared plumbing of the bip_ros nodes: parameters, QoS, messages, diagnostics, main().

Only nodes import this (it imports rclpy); the algorithm lives in the ROS-free modules.
"""
from __future__ import annotations

import math
import signal
import sys
import threading
import time
from typing import Any, Callable, Iterable, Sequence

import numpy as np
import rclpy
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
import rclpy.executors
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

# ---------------------------------------------------------------------- QoS, on purpose
#: Sensor streams (hand, measured pressures): best effort, keep last 5.
SENSOR_QOS = qos_profile_sensor_data
#: Commands and trajectories: reliable, keep last 1 (only the newest matters).
COMMAND_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                         depth=1, durability=DurabilityPolicy.VOLATILE)
#: Reliable streams where a short backlog is fine (references, phase).
RELIABLE_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                          depth=10, durability=DurabilityPolicy.VOLATILE)
#: State that late joiners need (e.g. latched status).
LATCHED_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                         depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)


class StartupError(Exception):
    """A node cannot start (bad parameter, missing file); main() logs one line and exits 2."""


# ---------------------------------------------------------------------- parameters
def declare(node: Node, name: str, default: Any, description: str, *,
            read_only: bool = False, lo: float | None = None, hi: float | None = None,
            step: float = 0.0) -> Any:
    """Declare a parameter with a descriptor (description, range, read-only); return its value.

    Ranges are enforced by rclpy for ints and floats (``lo``/``hi`` inclusive). A value given
    on the command line or in a params file that violates the range raises at declaration;
    :func:`run` turns that into a one-line error and exit code 2.
    """
    desc = ParameterDescriptor(description=description, read_only=read_only)
    if lo is not None or hi is not None:
        if isinstance(default, bool):
            pass
        elif isinstance(default, int):
            desc.integer_range = [IntegerRange(from_value=int(lo if lo is not None else -2**31),
                                               to_value=int(hi if hi is not None else 2**31 - 1),
                                               step=int(step))]
        elif isinstance(default, float):
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(lo if lo is not None else -sys.float_info.max),
                to_value=float(hi if hi is not None else sys.float_info.max), step=float(step))]
    try:
        return node.declare_parameter(name, default, desc).value
    except Exception as exc:  # noqa: BLE001 - rclpy raises several parameter exception types
        raise StartupError(f'parameter {name!r}: {exc}') from None


def reject_changes(node: Node, validators: dict[str, Callable[[Any], str | None]]) -> None:
    """Install a set-parameters callback: each validator returns None (ok) or a reason."""
    def callback(params) -> SetParametersResult:
        for p in params:
            check = validators.get(p.name)
            if check is None:
                continue
            reason = check(p.value)
            if reason:
                return SetParametersResult(successful=False, reason=f'{p.name}: {reason}')
        return SetParametersResult(successful=True)
    node.add_on_set_parameters_callback(callback)


def positive(value) -> str | None:
    if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        return f'must be a finite number > 0, got {value!r}'
    return None


# ---------------------------------------------------------------------- time and messages
def stamp_to_sec(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def sec_to_stamp(t: float) -> Time:
    sec = math.floor(t)
    return Time(sec=int(sec), nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000)


def sec_to_duration(t: float) -> Duration:
    sec = math.floor(t)
    return Duration(sec=int(sec), nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000)


def now_sec(node: Node) -> float:
    return node.get_clock().now().nanoseconds * 1e-9


def joint_state(names: Sequence[str], positions: np.ndarray, stamp: Time,
                frame_id: str = '') -> JointState:
    msg = JointState()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = np.asarray(positions, dtype=float).tolist()
    return msg


def joint_trajectory(names: Sequence[str], times: np.ndarray, positions: np.ndarray,
                     stamp: Time, frame_id: str = '') -> JointTrajectory:
    """A JointTrajectory from arrays (``times (N,)`` s after ``stamp``, ``positions (N, D)``)
    that owns its points; nodes that publish repeatedly use :class:`TrajectoryBuilder`."""
    return TrajectoryBuilder(names, frame_id).build(times, positions, stamp)


def trajectory_arrays(msg: JointTrajectory) -> tuple[np.ndarray, np.ndarray]:
    """``(times (N,), positions (N, D))`` of a JointTrajectory; raises ValueError on bad shapes."""
    n_joints = len(msg.joint_names)
    times = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in msg.points])
    pos = np.array([np.asarray(p.positions, dtype=float) for p in msg.points]) if msg.points else \
        np.zeros((0, n_joints))
    if pos.ndim != 2 or pos.shape[1] != n_joints:
        raise ValueError(f'trajectory points do not all have {n_joints} positions')
    return times, pos


# ---------------------------------------------------------------------- diagnostics
class Diagnostics:
    """Publishes ``/diagnostics`` periodically from registered status functions.

    Each function returns ``(level, message, values)`` with ``level`` one of
    ``DiagnosticStatus.OK/WARN/ERROR/STALE`` and ``values`` a dict shown as key/values.
    """

    OK, WARN, ERROR, STALE = (DiagnosticStatus.OK, DiagnosticStatus.WARN,
                              DiagnosticStatus.ERROR, DiagnosticStatus.STALE)

    def __init__(self, node: Node, period_s: float = 1.0) -> None:
        self._node = node
        self._items: list[tuple[str, Callable[[], tuple[int, str, dict]]]] = []
        self._pub = node.create_publisher(DiagnosticArray, '/diagnostics', RELIABLE_QOS)
        self._timer = node.create_timer(period_s, self.publish)

    def add(self, name: str, fn: Callable[[], tuple[int, str, dict]]) -> None:
        self._items.append((name, fn))

    def publish(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self._node.get_clock().now().to_msg()
        for name, fn in self._items:
            try:
                level, text, values = fn()
            except Exception as exc:  # noqa: BLE001 - a diagnostics bug must not kill the node
                level, text, values = DiagnosticStatus.ERROR, f'diagnostics failed: {exc}', {}
            st = DiagnosticStatus(level=bytes([level]) if isinstance(level, int) else level,
                                  name=f'{self._node.get_name()}: {name}', message=text,
                                  hardware_id=self._node.get_name())
            st.values = [KeyValue(key=str(k), value=_fmt(v)) for k, v in values.items()]
            msg.status.append(st)
        self._pub.publish(msg)

    def destroy(self) -> None:
        self._node.destroy_timer(self._timer)
        self._node.destroy_publisher(self._pub)


def _fmt(v) -> str:
    return f'{v:.6g}' if isinstance(v, float) else str(v)


class RateMeter:
    """Achieved rate over a sliding window of event times (for diagnostics and benches)."""

    def __init__(self, window: int = 200) -> None:
        self._t = np.zeros(window)
        self._n = 0

    def tick(self, t: float | None = None) -> None:
        self._t[self._n % self._t.size] = time.monotonic() if t is None else t
        self._n += 1

    @property
    def count(self) -> int:
        return self._n

    def rate(self) -> float:
        k = min(self._n, self._t.size)
        if k < 2:
            return 0.0
        ts = np.sort(self._t[:k])
        span = ts[-1] - ts[0]
        return (k - 1) / span if span > 0 else 0.0


# ---------------------------------------------------------------------- main()
def make_executor():
    """rclpy's C++ EventsExecutor where this rclpy has it (Jazzy backport, several times less
    overhead per message than the Python executor: matters for the 500 Hz nodes on a small
    PC), else the SingleThreadedExecutor. ``BIP_ROS_EXECUTOR=single`` forces the latter."""
    import os
    if os.environ.get('BIP_ROS_EXECUTOR', '') != 'single':
        try:
            from rclpy.experimental import EventsExecutor
            return EventsExecutor()
        except ImportError:
            pass
    return rclpy.executors.SingleThreadedExecutor()


def run(make_node: Callable[[], Node], args: Iterable[str] | None = None) -> int:
    """The one entry-point shape: init, build, spin, clean shutdown; exit codes 0 / 2.

    rclpy's own signal handler would invalidate the context on SIGINT before ``close()``
    runs; here SIGINT and SIGTERM only set a flag that ends the spin loop, so
    ``close()`` runs with a live context (the driver ramps to safe and vents there), then
    the node is destroyed and rclpy shut down. A command line that rcl refuses (an
    unparseable ``--params-file``) and a :class:`StartupError` give one line and exit 2.
    """
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.signals import SignalHandlerOptions

    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:
        line = str(exc).splitlines()[0] if str(exc) else 'rcl initialisation failed'
        print(f'[ERROR] {line}', file=sys.stderr)
        return 2

    stop = threading.Event()

    def _interrupt(signum, frame):
        # Only set a flag: an exception raised from a signal handler can land inside a
        # pybind11 call (e.g. while rclpy takes a message) and come out as a RuntimeError.
        stop.set()

    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            previous[sig] = signal.signal(sig, _interrupt)
        except ValueError:          # not the main thread (tests): keep the defaults
            pass
    node = None
    code = 0
    try:
        node = make_node()
        executor = make_executor()
        executor.add_node(node)
        # Wake at least every 0.2 s to see the stop flag (rclpy's own signal handler, which
        # would wake the wait set, is off so that close() still has a live context).
        while rclpy.ok() and not stop.is_set():
            executor.spin_once(timeout_sec=0.2)
    except StartupError as exc:
        print(f'[ERROR] {exc}', file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for sig in previous:        # a second Ctrl-C during close() must not abort it
            signal.signal(sig, signal.SIG_IGN)
        if node is not None:
            close = getattr(node, 'close', None)
            if callable(close):
                try:
                    close()
                except Exception as exc:  # noqa: BLE001 - still shut down
                    print(f'[WARN] close failed: {exc}', file=sys.stderr)
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return code


class TrajectoryBuilder:
    """Builds JointTrajectory messages from arrays, reusing its point objects between calls
    (100 points x 27 joints: ~0.4 ms instead of ~2.5 ms point by point).

    The message returned by :meth:`build` shares those points with the builder: publish it
    (rclpy serialises on ``publish``) before the next ``build``, and do not keep it.
    """

    def __init__(self, names: Sequence[str], frame_id: str = '') -> None:
        import array as _array
        self._array = _array
        self.names = list(names)
        self.frame_id = frame_id
        self._pool: list[JointTrajectoryPoint] = []

    def build(self, times: np.ndarray, positions: np.ndarray, stamp: Time) -> JointTrajectory:
        times = np.asarray(times, dtype=float)
        pos = np.ascontiguousarray(positions, dtype=np.float64)
        n, d = times.shape[0], len(self.names)
        if pos.shape != (n, d):
            raise ValueError(f'positions must have shape ({n}, {d}), got {pos.shape}')
        while len(self._pool) < n:
            self._pool.append(JointTrajectoryPoint())
        sec = np.floor(times).astype(np.int64)
        nsec = np.round((times - sec) * 1e9).astype(np.int64)
        carry = nsec >= 1_000_000_000
        sec, nsec = sec + carry, np.where(carry, nsec - 1_000_000_000, nsec)
        flat = self._array.array('d')
        flat.frombytes(pos.tobytes())
        for i, (s, ns) in enumerate(zip(sec.tolist(), nsec.tolist())):
            p = self._pool[i]
            p.positions = flat[i * d:(i + 1) * d]
            tfs = p.time_from_start
            tfs.sec = s
            tfs.nanosec = ns
        msg = JointTrajectory()
        msg.header.stamp = stamp
        msg.header.frame_id = self.frame_id
        msg.joint_names = self.names
        msg.points = self._pool[:n]
        return msg
