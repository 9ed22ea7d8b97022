"""The predicted trajectory both BIP filters return (:class:`Rollout`), its phase / time grid
(:func:`rollout_grid`) and the grouping of DoFs by basis that evaluates it (:func:`basis_groups`;
:mod:`bip_ros.core.filter`, :mod:`bip_ros.core.ebip`).
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from .model import BipModel

__all__ = ['Rollout', 'rollout_grid', 'basis_groups']


class Rollout:
    """A predicted trajectory from the current phase to 1.

    ``observed`` (the predicted hand, for display) may be given as a function that computes
    it: it then runs on first access (a node that publishes only the controlled DoFs never
    pays for it)."""

    __slots__ = ('phases', 'times', 'controlled', 'controlled_std', '_observed')

    def __init__(self, phases: np.ndarray, times: np.ndarray, controlled: np.ndarray,
                 controlled_std: np.ndarray | None,
                 observed: np.ndarray | Callable[[], np.ndarray]) -> None:
        self.phases = phases                    # (N,)
        self.times = times                      # (N,) s from now (inf where velocity is 0)
        self.controlled = controlled            # (N, D_c) data units
        self.controlled_std = controlled_std    # (N, D_c) or None
        self._observed = observed               # (N, D_o) data units, or its function

    @property
    def observed(self) -> np.ndarray:
        """(N, D_o) data units: the predicted observed DoFs (the partner's hand)."""
        if callable(self._observed):
            self._observed = self._observed()
        return self._observed

    def replace(self, **changes) -> 'Rollout':
        """A copy with the named fields replaced (as :func:`dataclasses.replace`)."""
        fields = {'phases': self.phases, 'times': self.times, 'controlled': self.controlled,
                  'controlled_std': self.controlled_std, 'observed': self._observed}
        unknown = set(changes) - set(fields)
        if unknown:
            raise TypeError(f'Rollout has no field(s) {sorted(unknown)}')
        return Rollout(**{**fields, **changes})

    def __repr__(self) -> str:
        return (f'Rollout({self.phases.shape[0]} samples, phase {self.phases[0]:.3f}..'
                f'{self.phases[-1]:.3f}, {self.controlled.shape[1]} controlled DoFs)')


def rollout_grid(phi: float, vel: float, n_samples: int | None, time_step: float | None,
                  lookahead_s: float, cap: int) -> tuple[np.ndarray, np.ndarray]:
    """Phases and times of a roll-out from ``phi`` at phase velocity ``vel`` (both filters):
    ``n_samples`` evenly spaced in phase, or one sample every ``time_step`` s, at most ``cap``."""
    start = min(max(phi + vel * max(lookahead_s, 0.0), 0.0), 1.0)
    if (n_samples is None) == (time_step is None):
        raise ValueError('give exactly one of n_samples or time_step')
    if n_samples is not None:
        n = int(n_samples)
        if n < 1:
            raise ValueError(f'n_samples must be >= 1, got {n_samples}')
        if n > 1:
            phases = np.arange(n) * ((1.0 - start) / (n - 1)) + start
            phases[-1] = 1.0
        else:
            phases = np.array([start])
        if vel > 0:
            times = (phases - phi) * (1.0 / vel)
        else:
            times = np.full(n, np.inf)
            times[phases == phi] = 0.0
        return phases, times
    if not (math.isfinite(time_step) and time_step > 0):
        raise ValueError(f'time_step must be > 0, got {time_step}')
    step = vel * time_step
    n = cap if step <= 0 else min(cap, int(math.ceil((1.0 - start) / step - 1e-9)) + 1)
    n = max(n, 1)
    times = lookahead_s + time_step * np.arange(n)
    phases = np.minimum(start + step * np.arange(n), 1.0)
    return phases, times


def basis_groups(model: BipModel, dofs: np.ndarray) -> list[tuple]:
    """Group ``dofs`` by identical basis: ``(basis, columns, (k, B) weight indices)``.

    Columns index ``dofs``; weight indices index the concatenated weights of ``dofs``.
    """
    groups: dict = {}
    start = 0
    for j, d in enumerate(dofs):
        nb = model.bases[d].n_basis
        groups.setdefault(model.bases[d], []).append((j, np.arange(start, start + nb)))
        start += nb
    return [(b, np.array([j for j, _ in items]), np.stack([ix for _, ix in items]))
            for b, items in groups.items()]
