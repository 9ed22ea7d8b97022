"""Conversions between ROS messages and arrays / seconds.

The stamp arithmetic itself lives in :mod:`bip_ros.io.stamps` (ROS-free); this module only
builds and reads the messages with it.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Duration, Time
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from bip_ros.io.stamps import ns_to_sec, parts_to_sec, parts_to_sec_array, sec_to_parts, \
    sec_to_parts_array

INT32_MIN, INT32_MAX = -2**31, 2**31 - 1


def _int32_sec(t: float, what: str) -> tuple[int, int]:
    sec, nsec = sec_to_parts(t)
    if not INT32_MIN <= sec <= INT32_MAX:
        raise ValueError(f'{what}: {t!r} s does not fit builtin_interfaces int32 seconds')
    return sec, nsec


def stamp_to_sec(stamp: Time | Duration) -> float:
    """Seconds of a Time or Duration message."""
    return parts_to_sec(stamp.sec, stamp.nanosec)


def sec_to_stamp(t: float) -> Time:
    """A Time message for ``t`` s, rounded to the nanosecond with carry; ``ValueError`` when
    ``t`` is not finite or outside the int32 seconds of the message."""
    sec, nsec = _int32_sec(t, 'stamp')
    return Time(sec=sec, nanosec=nsec)


def sec_to_duration(t: float) -> Duration:
    """A Duration message for ``t`` s (negative: ``sec`` < 0, ``nanosec`` >= 0), as
    :func:`sec_to_stamp`."""
    sec, nsec = _int32_sec(t, 'duration')
    return Duration(sec=sec, nanosec=nsec)


def now_sec(node: Node) -> float:
    return ns_to_sec(node.get_clock().now().nanoseconds)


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
    times = point_times(msg)
    pos = np.array([np.asarray(p.positions, dtype=float) for p in msg.points]) if msg.points else \
        np.zeros((0, n_joints))
    if pos.ndim != 2 or pos.shape[1] != n_joints:
        raise ValueError(f'trajectory points do not all have {n_joints} positions')
    return times, pos


def point_times(msg: JointTrajectory) -> np.ndarray:
    """The ``time_from_start`` of every point of a JointTrajectory, s (N,)."""
    parts = np.array([(p.time_from_start.sec, p.time_from_start.nanosec) for p in msg.points],
                     dtype=np.int64).reshape(-1, 2)
    return parts_to_sec_array(parts[:, 0], parts[:, 1])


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
        sec, nsec = sec_to_parts_array(times)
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


#: the joint names of ``bip/phase`` (sensor_msgs/JointState): ``phase`` carries the phase
#: (position) and phase velocity (velocity), ``phase_std`` their standard deviations
PHASE_JOINTS = ('phase', 'phase_std')


def phase_state(phase: float, phase_velocity: float, phase_std: float,
                phase_velocity_std: float, stamp: Time) -> JointState:
    """The ``bip/phase`` message: a JointState whose joint names say what each value is
    (plotted by name in PlotJuggler / Foxglove as ``phase/position``, ``phase/velocity``,
    ``phase_std/position``, ``phase_std/velocity``)."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(PHASE_JOINTS)
    msg.position = [float(phase), float(phase_std)]
    msg.velocity = [float(phase_velocity), float(phase_velocity_std)]
    return msg


def phase_values(msg: JointState) -> tuple[float, float, float, float]:
    """(phase, phase velocity, phase std, phase velocity std) of a ``bip/phase`` message,
    found by joint name (NaN for what it lacks)."""
    out = [float('nan')] * 4
    for k, joint in enumerate(PHASE_JOINTS):
        if joint in msg.name:
            i = list(msg.name).index(joint)
            if i < len(msg.position):
                out[2 * k] = float(msg.position[i])
            if i < len(msg.velocity):
                out[2 * k + 1] = float(msg.velocity[i])
    return out[0], out[1], out[2], out[3]
