"""Gaussian basis functions over phase and the regularised least-squares weight fit."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GaussianBasis:
    """``n_basis`` Gaussian bumps with centres evenly spread over phase [0, 1].

    ``width`` is the standard deviation of each bump, in phase units. The default is the
    centre spacing, which gives smooth, well overlapping bases (the usual ProMP/BIP choice).
    """

    n_basis: int
    width: float | None = None

    def __post_init__(self) -> None:
        if int(self.n_basis) != self.n_basis or self.n_basis < 1:
            raise ValueError(f'n_basis must be a positive integer, got {self.n_basis!r}')
        if self.width is not None and not (np.isfinite(self.width) and self.width > 0):
            raise ValueError(f'basis width must be a positive number, got {self.width!r}')
        centers = np.array([0.5]) if self.n_basis == 1 else np.linspace(0.0, 1.0, self.n_basis)
        centers.setflags(write=False)
        object.__setattr__(self, '_centers', centers)
        object.__setattr__(self, '_inv_var', 1.0 / self.sigma ** 2)

    @property
    def centers(self) -> np.ndarray:
        return self._centers

    @property
    def sigma(self) -> float:
        if self.width is not None:
            return float(self.width)
        return 1.0 / max(self.n_basis - 1, 1)

    def values(self, phase: np.ndarray | float) -> np.ndarray:
        """Basis matrix ``(len(phase), n_basis)``."""
        phase = np.atleast_1d(np.asarray(phase, dtype=float))
        diff = phase[:, None] - self._centers[None, :]
        return np.exp((-0.5 * self._inv_var) * (diff * diff))

    def derivatives(self, phase: np.ndarray | float) -> np.ndarray:
        """d(basis)/d(phase), ``(len(phase), n_basis)``."""
        phase = np.atleast_1d(np.asarray(phase, dtype=float))
        diff = phase[:, None] - self._centers[None, :]
        inv_var = self._inv_var
        return -diff * inv_var * np.exp(-0.5 * diff * diff * inv_var)

    def values_and_derivatives(self, phase: float) -> tuple[np.ndarray, np.ndarray]:
        """Both rows at a single phase, sharing the exponential (hot path of the filter)."""
        diff = phase - self._centers
        inv_var = self._inv_var
        value = np.exp(-0.5 * diff * diff * inv_var)
        return value, -diff * inv_var * value

    def to_dict(self) -> dict:
        return {'n_basis': int(self.n_basis), 'width': self.width}

    @classmethod
    def from_dict(cls, data: dict) -> 'GaussianBasis':
        return cls(int(data['n_basis']), None if data.get('width') is None else float(data['width']))


def fit_weights(phase: np.ndarray, y: np.ndarray, basis: GaussianBasis,
                ridge: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Ridge-regularised least squares of ``y (T,)`` or ``(T, k)`` on the basis at ``phase``.

    Solves ``(Phi' Phi + ridge * tr(Phi' Phi)/B * I) w = Phi' y``. Returns the weights and the
    residuals ``y - Phi w``.
    """
    Phi = basis.values(phase)
    gram = Phi.T @ Phi
    lam = ridge * np.trace(gram) / basis.n_basis
    w = np.linalg.solve(gram + lam * np.eye(basis.n_basis), Phi.T @ y)
    return w, y - Phi @ w
