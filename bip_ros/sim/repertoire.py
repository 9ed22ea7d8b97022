"""The interactions the simulator can perform: handshake, fist bump and high five.

Each :class:`InteractionKind` is where the two hands meet: the robot hand end points of the
hand-crafted training trajectories (a 2 x 2 x 3 grid) and of the static tests, the box the
leading partner draws their own end point from, and the human hand centre relative to the
robot hand at contact. Positions in m in the robot base frame (REP-103).

The handshake is the paper's interaction: its lead box and contact offset are the
``sim_partner`` parameters (``PartnerConfig``), so everything that does not name an
interaction is unchanged. A fist bump meets in front of the chest (higher and more central
than a handshake, knuckles forward), a high five above the shoulder (palm high, closer to the
robot). The boxes are >= 12 cm apart in height (and ~10 cm sideways), so the end points of
two interactions never come close.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bip_ros.params.nodes.sim_partner import INTERACTIONS as _NAMES

__all__ = ['INTERACTIONS', 'DEFAULT_INTERACTION', 'InteractionKind', 'interaction_kind',
           'check_interaction']

DEFAULT_INTERACTION = 'handshake'


def _grid(xs, ys, zs) -> np.ndarray:
    return np.array([(x, y, z) for x in xs for y in ys for z in zs], dtype=float)


@dataclass(frozen=True)
class InteractionKind:
    """Where the hands meet in one interaction (see module doc)."""

    name: str
    training_end_points: np.ndarray          # (12, 3) robot hand, training trajectories
    static_test_end_points: np.ndarray       # (4, 3) robot hand, static tests
    lead_goal_min_xyz: tuple[float, float, float] | None   # None: the PartnerConfig box
    lead_goal_max_xyz: tuple[float, float, float] | None
    contact_offset_xyz: tuple[float, float, float] | None  # None: PartnerConfig's


_KINDS = {
    'handshake': InteractionKind(
        'handshake',
        _grid((0.33, 0.46), (-0.30, -0.16), (-0.24, -0.14, -0.04)),
        np.array([(0.38, -0.25, -0.20), (0.47, -0.21, -0.09), (0.36, -0.19, -0.07),
                  (0.42, -0.28, -0.16)]),
        None, None, None),
    'fist_bump': InteractionKind(
        'fist_bump',
        _grid((0.40, 0.49), (-0.08, 0.02), (0.10, 0.15, 0.20)),
        np.array([(0.43, -0.05, 0.12), (0.47, 0.0, 0.18), (0.41, 0.01, 0.14),
                  (0.46, -0.07, 0.19)]),
        (0.46, -0.09, 0.10), (0.56, 0.03, 0.21), (0.06, 0.0, 0.0)),
    'high_five': InteractionKind(
        'high_five',
        _grid((0.26, 0.34), (-0.32, -0.21), (0.32, 0.385, 0.45)),
        np.array([(0.28, -0.28, 0.35), (0.32, -0.24, 0.43), (0.27, -0.22, 0.39),
                  (0.31, -0.30, 0.33)]),
        (0.30, -0.33, 0.32), (0.38, -0.20, 0.46), (0.04, 0.0, 0.0)),
}

#: the interactions the simulator performs, the default first (the sim_partner choices)
INTERACTIONS: tuple[str, ...] = tuple(_KINDS)
if INTERACTIONS != _NAMES:
    raise ImportError('sim.repertoire and params.nodes.sim_partner disagree on the interactions')


def check_interaction(name: str) -> str:
    """``name`` if it is a known interaction, else ``ValueError``."""
    if name not in _KINDS:
        raise ValueError(f'interaction must be one of {", ".join(INTERACTIONS)} (got {name!r})')
    return name


def interaction_kind(name: str = DEFAULT_INTERACTION) -> InteractionKind:
    """The :class:`InteractionKind` called ``name``."""
    return _KINDS[check_interaction(name)]
