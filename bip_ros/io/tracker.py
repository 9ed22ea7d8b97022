"""ROS-free pieces of the tracker bridge: static frame transform, UDP packet parsing, body
selection for Azure Kinect marker arrays, resampling and smoothing of 3-D hand samples.

Units: metres, seconds. Frames: the output is the robot base frame (REP-103: x forward,
y left, z up).
"""
from __future__ import annotations

import math
import struct
from collections.abc import Sequence

import numpy as np

__all__ = ['StaticTransform', 'parse_udp', 'UDP_STRUCT', 'select_body', 'Resampler',
           'ExponentialSmoother', 'OneEuroFilter', 'AZURE_KINECT_HAND_RIGHT']

#: k4abt_joint_id_t K4ABT_JOINT_HAND_RIGHT; the Azure Kinect ROS driver publishes one Marker per
#: joint with ``id = body_id * 100 + joint_index`` (positions in m, depth camera frame).
AZURE_KINECT_HAND_RIGHT = 15
#: Binary UDP packet: little-endian ``t, x, y, z`` as float64 (32 bytes).
UDP_STRUCT = struct.Struct('<dddd')
_AXES = {'x': 0, 'y': 1, 'z': 2}


def _rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (fixed-axis roll, pitch, yaw as in ROS)."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


class StaticTransform:
    """``p_out = R(rpy) @ A @ p_in + t``.

    ``axes`` first permutes/flips the input axes: ``axes[i]`` names the input axis (``x``,
    ``y``, ``z``, optionally prefixed ``-``) that becomes intermediate axis ``i``; e.g. an
    optical frame (x right, y down, z forward) to REP-103 is ``['z', '-x', '-y']``. Then the
    rotation (roll, pitch, yaw in rad, fixed axes) and the translation (m) of the sensor frame
    in the robot frame. Raises ValueError on a bad specification.
    """

    def __init__(self, translation: Sequence[float] = (0.0, 0.0, 0.0),
                 rpy: Sequence[float] = (0.0, 0.0, 0.0),
                 axes: Sequence[str] = ('x', 'y', 'z')) -> None:
        t = np.asarray(translation, dtype=float)
        r = np.asarray(rpy, dtype=float)
        if t.shape != (3,) or not np.all(np.isfinite(t)):
            raise ValueError(f'translation must be 3 finite numbers, got {list(translation)!r}')
        if r.shape != (3,) or not np.all(np.isfinite(r)):
            raise ValueError(f'rpy must be 3 finite numbers, got {list(rpy)!r}')
        axes = [str(a).strip().lower() for a in axes]
        if len(axes) != 3 or sorted(a.lstrip('+-') for a in axes) != ['x', 'y', 'z'] or \
                any(a.count('-') + a.count('+') > 1 for a in axes):
            raise ValueError(f"axes must be a permutation of x, y, z with optional '-', got "
                             f'{axes!r}')
        a = np.zeros((3, 3))
        for i, spec in enumerate(axes):
            a[i, _AXES[spec.lstrip('+-')]] = -1.0 if spec.startswith('-') else 1.0
        self.matrix = _rpy_matrix(*r) @ a
        self.translation = t

    def apply(self, p) -> np.ndarray:
        """Transform points ``(3,)`` or ``(N, 3)``."""
        p = np.asarray(p, dtype=float)
        return p @ self.matrix.T + self.translation


def parse_udp(data: bytes) -> tuple[float, np.ndarray]:
    """``(t, xyz)`` from one datagram; raises ValueError (one line) on a bad packet.

    Accepted: ASCII ``t x y z`` (whitespace or comma separated, optional trailing newline), or
    32 bytes of little-endian float64 ``<dddd``. All four values must be finite.
    """
    vals = None
    try:
        text = data.decode('ascii')
    except UnicodeDecodeError:
        text = None
    if text is not None:
        parts = text.replace(',', ' ').split()
        if len(parts) == 4:
            try:
                vals = [float(p) for p in parts]
            except ValueError:
                vals = None
    if vals is None and len(data) == UDP_STRUCT.size:
        vals = list(UDP_STRUCT.unpack(data))
    if vals is None:
        raise ValueError(f'udp: expected ASCII "t x y z" or 32 bytes <dddd, got {len(data)} '
                         'bytes')
    if not all(math.isfinite(v) for v in vals):
        raise ValueError('udp: non-finite value')
    return vals[0], np.array(vals[1:])


def select_body(points: dict[int, np.ndarray], mode: str, body_id: int = 0) -> int | None:
    """Which body to use: ``first`` (lowest id), ``id`` (exactly ``body_id``) or ``nearest``
    (smallest distance of its hand point from the origin of the output frame)."""
    if not points:
        return None
    if mode == 'first':
        return min(points)
    if mode == 'id':
        return body_id if body_id in points else None
    if mode == 'nearest':
        return min(points, key=lambda b: float(np.linalg.norm(points[b])))
    raise ValueError(f'body selection must be nearest, first or id, got {mode!r}')


class Resampler:
    """Latest-sample hold or linear interpolation between the two newest samples."""

    def __init__(self, mode: str = 'hold', delay_s: float = 0.0) -> None:
        if mode not in ('hold', 'linear'):
            raise ValueError(f"resample must be 'hold' or 'linear', got {mode!r}")
        self.mode = mode
        self.delay_s = float(delay_s)
        self._prev: tuple[float, np.ndarray] | None = None
        self._last: tuple[float, np.ndarray] | None = None

    def add(self, t: float, p: np.ndarray) -> None:
        self._prev, self._last = self._last, (float(t), np.asarray(p, dtype=float).copy())

    def reset(self) -> None:
        self._prev = self._last = None

    @property
    def last_time(self) -> float | None:
        return None if self._last is None else self._last[0]

    def value(self, t: float) -> np.ndarray | None:
        if self._last is None:
            return None
        if self.mode == 'hold' or self._prev is None:
            return self._last[1].copy()
        (t0, p0), (t1, p1) = self._prev, self._last
        tq = t - self.delay_s
        if t1 <= t0 or tq >= t1:
            return p1.copy()
        if tq <= t0:
            return p0.copy()
        w = (tq - t0) / (t1 - t0)
        return (1 - w) * p0 + w * p1


class ExponentialSmoother:
    """First-order low pass with time constant ``tau_s`` and measured ``dt``."""

    def __init__(self, tau_s: float) -> None:
        if not (math.isfinite(tau_s) and tau_s >= 0):
            raise ValueError(f'tau_s must be finite and >= 0, got {tau_s!r}')
        self.tau_s = float(tau_s)
        self.x: np.ndarray | None = None

    def reset(self) -> None:
        self.x = None

    def __call__(self, p: np.ndarray, dt: float) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        if self.x is None or self.tau_s == 0 or not (dt > 0):
            self.x = p.copy() if self.x is None or self.tau_s == 0 else self.x
            return self.x.copy()
        a = -math.expm1(-dt / self.tau_s)
        self.x = self.x + a * (p - self.x)
        return self.x.copy()


class OneEuroFilter:
    """One-euro filter (Casiez et al., CHI 2012), vectorised over the 3 axes: a low pass whose
    cutoff ``min_cutoff + beta * |speed|`` (Hz) rises with the speed (less lag when moving)."""

    def __init__(self, min_cutoff: float = 1.0, beta: float = 0.5, d_cutoff: float = 1.0) -> None:
        for nm, v in (('min_cutoff', min_cutoff), ('d_cutoff', d_cutoff)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f'{nm} must be finite and > 0, got {v!r}')
        if not (math.isfinite(beta) and beta >= 0):
            raise ValueError(f'beta must be finite and >= 0, got {beta!r}')
        self.min_cutoff, self.beta, self.d_cutoff = float(min_cutoff), float(beta), float(d_cutoff)
        self.x: np.ndarray | None = None
        self.dx: np.ndarray | None = None

    @staticmethod
    def _alpha(cutoff, dt):
        tau = 1.0 / (2 * math.pi * cutoff)
        return 1.0 / (1.0 + tau / dt)

    def reset(self) -> None:
        self.x = self.dx = None

    def __call__(self, p: np.ndarray, dt: float) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        if self.x is None or not (dt > 0):
            if self.x is None:
                self.x, self.dx = p.copy(), np.zeros_like(p)
            return self.x.copy()
        dx = (p - self.x) / dt
        a_d = self._alpha(self.d_cutoff, dt)
        self.dx = self.dx + a_d * (dx - self.dx)
        cutoff = self.min_cutoff + self.beta * np.abs(self.dx)
        a = 1.0 / (1.0 + 1.0 / (2 * np.pi * cutoff * dt))
        self.x = self.x + a * (p - self.x)
        return self.x.copy()
