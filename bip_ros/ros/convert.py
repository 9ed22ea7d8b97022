"""Conversions between ROS messages and arrays / seconds (the only home of stamp arithmetic)."""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Duration, Time
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint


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
