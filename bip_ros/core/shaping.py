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

__all__ = ['shape_trajectory']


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
