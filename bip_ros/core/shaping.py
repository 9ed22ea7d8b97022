"""The published trajectory's last shaping: the lag lead, then the feasibility projection.

One function, :func:`shape_trajectory`, is the hook both publishers call on a fresh roll-out
(``bip_node`` before it builds ``/bip/trajectory``, the closed-loop simulator before its
smoother samples it): lead each muscle by its identified lag (:mod:`bip_ros.core.leadlag`),
then project onto the reachable set from the commanded pressure
(:mod:`bip_ros.core.feasible`), and report the std of the result with the clipped part.
"""
from __future__ import annotations

import numpy as np

from .feasible import ReachableSet, clipped_std, project
from .leadlag import LagModel, lead

__all__ = ['shape_trajectory', 'TrajectoryShaper']


def shape_trajectory(times: np.ndarray, values: np.ndarray, std: np.ndarray | None,
                     lag: LagModel | None, reach: ReachableSet | None,
                     anchor: tuple[np.ndarray, float] | None = None,
                     ) -> tuple[np.ndarray, np.ndarray | None]:
    """``(values, std)`` of a roll-out (``times`` (N,) s, ``values``/``std`` (N, n) Pa) led by
    ``lag`` (None: not led) and projected onto ``reach`` (None: not projected) from
    ``anchor`` = (commanded pressure (n,), its age in s at the trajectory's stamp). The std is
    the led std widened by the clipped part (``feasible.clipped_std``); None stays None unless
    something was clipped."""
    v = np.asarray(values, float)
    s = None if std is None else np.asarray(std, float)
    if lag is not None:
        v = lead(times, v, lag.lead_s)
        if s is not None:
            s = lead(times, s, lag.lead_s)
    if reach is None:
        return v, s
    a, age = (None, 0.0) if anchor is None else anchor
    out = project(times, v, reach, a, age + float(np.asarray(times, float)[0]))
    if s is None and np.array_equal(out, v):
        return out, None
    return out, clipped_std(v, out, s)


class TrajectoryShaper:
    """The feasibility projection of a stream of published trajectories: each one starts from
    where the previous one puts the robot at its stamp (the rest pressures for the first of
    an interaction, :meth:`reset`). Used by bip_node and the closed-loop simulator.

    With the robot's commanded pressure (:meth:`observe_reference`, ``/pam/reference``) the
    anchor is checked against it: the reference at ``t`` is what the chain makes the pressure
    ``lead_s`` later, so when it is more than ``tolerance_pa`` away (any muscle) from what the
    previous trajectory (or rest) predicts for ``t + lead_s``, the robot is not where the
    previous trajectory says (a glide to rest after a stall or a stale trajectory, the end of
    an earlier interaction's glide) and the next trajectory starts from the reference
    instead, so it is reachable from where the robot really is (``reanchored`` counts it).
    ``tolerance_pa`` 0 turns the check off; its default for the graph and the closed-loop
    simulator is bip_node's ``reference_anchor_tolerance_pa``.
    """

    def __init__(self, reach: ReachableSet, rest: np.ndarray, lead_s: float = 0.0,
                 tolerance_pa: float = 0.0, max_reference_age_s: float = 0.5) -> None:
        self.reach = reach
        self.rest = np.asarray(rest, float)
        self.lead_s = float(lead_s)
        self.tolerance_pa = float(tolerance_pa)
        self.max_reference_age_s = float(max_reference_age_s)
        self._ref: tuple[float, np.ndarray] | None = None
        self.reanchored = 0
        self.reset()

    def reset(self) -> None:
        """A new interaction: the next trajectory starts from rest (or the reference, when the
        robot is not at rest)."""
        self._prev: tuple[float, np.ndarray, np.ndarray] | None = None

    def observe_reference(self, t: float, reference: np.ndarray) -> None:
        """The robot's commanded pressure (n,) Pa at ``t`` s (the smoother's output)."""
        r = np.asarray(reference, float)
        if r.shape == self.rest.shape and np.all(np.isfinite(r)) and np.isfinite(t):
            self._ref = (float(t), r.copy())

    def _predicted(self, t: float) -> np.ndarray:
        """Where the last published trajectory puts the robot at ``t`` (rest before one)."""
        if self._prev is None:
            return self.rest.copy()
        t0, times, values = self._prev
        tau = t - t0
        return np.array([np.interp(tau, times, values[:, j]) for j in range(values.shape[1])])

    def anchor(self, stamp: float) -> np.ndarray:
        """Where the last published trajectory puts the robot at ``stamp`` (rest before one)."""
        return self._predicted(stamp)

    def anchor_at(self, stamp: float) -> tuple[np.ndarray, float]:
        """The projection's anchor for a trajectory stamped ``stamp``: (pressure (n,), its
        time in s before ``stamp``); the reference's when the robot is not following the
        previous trajectory (see the class doc)."""
        if self._ref is not None and self.tolerance_pa > 0:
            t_r, r = self._ref
            if stamp - self.max_reference_age_s <= t_r <= stamp + 1.0:
                at = t_r + self.lead_s
                if np.max(np.abs(r - self._predicted(at))) > self.tolerance_pa:
                    self.reanchored += 1
                    return np.clip(r, self.reach.lo, self.reach.hi), stamp - at
        return self._predicted(stamp), 0.0

    def __call__(self, stamp: float, times: np.ndarray, values: np.ndarray,
                 std: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None]:
        """The feasible ``(values, std)`` of the trajectory stamped ``stamp`` (s); remembered
        as the next one's anchor."""
        times = np.asarray(times, float)
        out, s = shape_trajectory(times, values, std, None, self.reach, self.anchor_at(stamp))
        self._prev = (float(stamp), times.copy(), out.copy())
        return out, s
