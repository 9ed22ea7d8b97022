"""A smooth stand-in for the musculoskeletal arm: muscle pressures -> right-hand position.

The real robot has no joint sensors and no kinematic model; the simulator only needs a map
that is smooth, nonlinear, saturating and redundant. Pressures are normalised per muscle,
``u = (p - rest) / (max - min)``; eight joint-like coordinates are
``q = q_rest + span * tanh(W u)``, where ``W`` holds an anatomical agonist (+) / antagonist (-)
table plus a small seeded random coupling; a chain of shoulder girdle translations, a
3-DoF shoulder, an elbow, forearm pronation and a wrist gives the hand centre. Positions are
metres in the robot base frame (REP-103: x forward, y left, z up) with the base near the right
shoulder. At rest pressures the arm hangs with the hand near (0.15, -0.25, -0.30) m; handshake
end points lie in front (x ~ 0.3-0.5 m).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from bip_ros.params import MuscleSet

__all__ = ['JOINTS', 'RobotModel']

# joint: (rest value, span) ; angles in rad, girdle translations in m
JOINTS: dict[str, tuple[float, float]] = {
    'girdle_elevation': (0.0, 0.04),
    'girdle_protraction': (0.0, 0.04),
    'shoulder_flexion': (0.0, 1.3),
    'shoulder_abduction': (0.12, 0.6),
    'humeral_rotation': (0.0, 0.7),
    'elbow_flexion': (0.55, 1.3),
    'pronation': (0.0, 0.9),
    'wrist_flexion': (0.0, 0.7),
}

# muscle -> {joint: weight}; positive = agonist. Muscles absent here only get random coupling.
_ACTION: dict[str, dict[str, float]] = {
    'trapezius_upper': {'girdle_elevation': 2.0},
    'trapezius_lower': {'girdle_elevation': -2.0},
    'serratus_anterior': {'girdle_protraction': 2.0},
    'rhomboid': {'girdle_protraction': -2.0},
    'pectoralis_major': {'girdle_protraction': 0.5, 'shoulder_flexion': 0.8,
                         'shoulder_abduction': -0.8, 'humeral_rotation': -0.5},
    'latissimus_dorsi': {'shoulder_flexion': -1.2, 'shoulder_abduction': -0.8},
    'deltoid_anterior': {'shoulder_flexion': 1.8, 'shoulder_abduction': 0.3},
    'deltoid_middle': {'shoulder_abduction': 1.8},
    'deltoid_posterior': {'shoulder_flexion': -1.5, 'shoulder_abduction': 0.3},
    'supraspinatus': {'shoulder_abduction': 1.2},
    'infraspinatus': {'humeral_rotation': 1.6},
    'subscapularis': {'humeral_rotation': -1.6},
    'teres_major': {'shoulder_flexion': -0.6, 'shoulder_abduction': -0.8,
                    'humeral_rotation': -0.4},
    'coracobrachialis': {'shoulder_flexion': 1.0, 'shoulder_abduction': -0.5},
    'biceps_long': {'elbow_flexion': 1.4, 'shoulder_flexion': 0.5},
    'biceps_short': {'elbow_flexion': 1.4, 'pronation': -0.5},
    'triceps_long': {'elbow_flexion': -1.5, 'shoulder_flexion': -0.4},
    'triceps_lateral': {'elbow_flexion': -1.6},
    'anconeus': {'elbow_flexion': -0.8},
    'brachialis': {'elbow_flexion': 1.6},
    'brachioradialis': {'elbow_flexion': 1.0, 'pronation': 0.3},
    'pronator_teres': {'pronation': 1.8, 'elbow_flexion': 0.3},
    'supinator': {'pronation': -1.8},
    'flexor_carpi_radialis': {'wrist_flexion': 1.5},
    'flexor_carpi_ulnaris': {'wrist_flexion': 1.5},
    'extensor_carpi_radialis': {'wrist_flexion': -1.5},
    'extensor_carpi_ulnaris': {'wrist_flexion': -1.5},
}


@dataclass(frozen=True)
class ArmGeometry:
    """Link lengths (m) and the shoulder centre in the base frame."""

    shoulder: tuple[float, float, float] = (0.0, -0.20, 0.20)
    upper_arm_m: float = 0.28
    forearm_m: float = 0.25
    hand_m: float = 0.08
    coupling_std: float = 0.15


def _rx(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1),
                     np.stack([z, s, c], -1)], -2)


def _ry(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1),
                     np.stack([-s, z, c], -1)], -2)


def _rz(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1),
                     np.stack([z, z, o], -1)], -2)


class RobotModel:
    """Pressures (n_muscles,) or (N, n_muscles) Pa -> hand position (3,) or (N, 3) m."""

    def __init__(self, muscles: MuscleSet | None = None, seed: int = 0,
                 geometry: ArmGeometry = ArmGeometry()) -> None:
        self.muscles = muscles if muscles is not None else MuscleSet.load()
        self.geometry = geometry
        names = list(JOINTS)
        w = np.zeros((len(names), self.muscles.n))
        for j, m in enumerate(self.muscles.names):
            for joint, weight in _ACTION.get(m, {}).items():
                w[names.index(joint), j] = weight
        rng = np.random.default_rng(seed)
        w += geometry.coupling_std * rng.standard_normal(w.shape)
        self.weights = w
        self.joint_rest = np.array([JOINTS[n][0] for n in names])
        self.joint_span = np.array([JOINTS[n][1] for n in names])
        self._rest = np.asarray(self.muscles.rest_pa, dtype=float)
        self._range = np.maximum(np.asarray(self.muscles.max_pa) - self.muscles.min_pa, 1.0)

    # -- forward model ---------------------------------------------------------------------
    def joints(self, pressures: np.ndarray) -> np.ndarray:
        """Joint-like coordinates (..., 8) from pressures (..., n_muscles)."""
        u = (np.asarray(pressures, dtype=float) - self._rest) / self._range
        return self.joint_rest + self.joint_span * np.tanh(u @ self.weights.T)

    def forward(self, q: np.ndarray) -> np.ndarray:
        """Hand centre (..., 3) from joint coordinates (..., 8)."""
        g = self.geometry
        q = np.asarray(q, dtype=float)
        shoulder = np.asarray(g.shoulder) + np.stack(
            [q[..., 1], np.zeros_like(q[..., 0]), q[..., 0]], -1)
        # zero angles: arm hangs along -z; flexion swings it forward (+x), abduction out (-y)
        r1 = _ry(-q[..., 2]) @ _rx(-q[..., 3]) @ _rz(q[..., 4])
        down = np.array([0.0, 0.0, -1.0])
        elbow = shoulder + g.upper_arm_m * (r1 @ down)
        r2 = r1 @ _ry(-q[..., 5])
        wrist = elbow + g.forearm_m * (r2 @ down)
        r3 = r2 @ _rz(q[..., 6]) @ _ry(-q[..., 7])
        return wrist + r3 @ np.array([0.015, 0.0, -g.hand_m])

    def hand_position(self, pressures: np.ndarray) -> np.ndarray:
        """Right-hand position (3,) or (N, 3) m for pressures (n,) or (N, n) Pa."""
        p = np.asarray(pressures, dtype=float)
        if p.shape[-1] != self.muscles.n or p.ndim not in (1, 2):
            raise ValueError(f'pressures must have shape ({self.muscles.n},) or '
                             f'(N, {self.muscles.n}), got {p.shape}')
        return self.forward(self.joints(p))

    @property
    def rest_hand(self) -> np.ndarray:
        return self.hand_position(self._rest)

    # -- approximate inverse ---------------------------------------------------------------
    def handshake_pressures(self, target_xyz: np.ndarray, active: np.ndarray | None = None,
                            regularisation: float = 0.05, start: np.ndarray | None = None,
                            ) -> np.ndarray:
        """Pressures (n,) Pa that put the hand near ``target_xyz``, searched from ``start``
        (default rest) within the muscle limits; muscles where ``active`` is False keep their
        start pressure. ``regularisation`` weighs staying near the start (in normalised units)
        and makes the redundant solution unique."""
        target = np.asarray(target_xyz, dtype=float).reshape(3)
        p0 = self._rest.copy() if start is None else np.asarray(start, dtype=float).copy()
        act = np.ones(self.muscles.n, bool) if active is None else np.asarray(active, bool)
        idx = np.flatnonzero(act)
        lo = (self.muscles.min_pa[idx] - p0[idx]) / self._range[idx]
        hi = (self.muscles.max_pa[idx] - p0[idx]) / self._range[idx]

        def pressures(x: np.ndarray) -> np.ndarray:
            p = np.broadcast_to(p0, x.shape[:-1] + p0.shape).copy()
            p[..., idx] += x * self._range[idx]
            return p

        def resid(x: np.ndarray) -> np.ndarray:
            return np.concatenate([(self.hand_position(pressures(x)) - target) / 0.01,
                                   regularisation * x])

        def jac(x: np.ndarray) -> np.ndarray:  # batched forward differences
            h = 1e-6
            xs = x + h * np.vstack([np.zeros(idx.size), np.eye(idx.size)])
            hands = self.hand_position(pressures(xs)) / 0.01
            j_hand = (hands[1:] - hands[0]).T / h
            return np.vstack([j_hand, regularisation * np.eye(idx.size)])

        sol = least_squares(resid, np.zeros(idx.size), jac=jac,
                            bounds=(lo - 1e-12, hi + 1e-12), xtol=1e-8, ftol=1e-8)
        p = p0.copy()
        p[idx] += sol.x * self._range[idx]
        return np.clip(p, self.muscles.min_pa, self.muscles.max_pa)
