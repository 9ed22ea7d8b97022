"""Which primitive is a reach heading for? A likelihood of the hand's path that ignores timing.

Recognising a primitive by its filter's innovations compares the observed hand with each
primitive's expected hand *at the filter's phase*: the onset of the reach, its speed and the
demonstrations' own timing (a human following a robot ramp) then weigh as much as where the
hand goes, and a partner who leads at their own pace looks like whichever primitive expects
the onset at that moment. :class:`ReachLikelihood` scores shape only.

**Model.** A reach is goal directed (hand paths are close to straight, Flash & Hogan 1985):
the hand moves from the start point ``y0`` (where it rested, the first observations of the
interaction) towards an end point ``e``, and after a fraction ``rho`` of the way it is at::

    y = y0 + rho (e - y0) + n,   e ~ N(mu_k, S_k + tau^2 I),   n ~ N(0, sigma^2 I)

with ``mu_k, S_k`` the end point of primitive ``k``'s prior over hand paths (phase 1 of its
ProMP prior, data units), ``tau`` the extra spread of the partners' own end points and of a
path's bend, and ``sigma`` the tracking noise. The progress ``rho`` is unknown: it is
marginalised under a uniform prior on ``[0, rho_max]`` (a grid), so the likelihood holds for
any speed profile (time-warp invariant); only the *direction* of travel from ``y0`` and how
far along it the hand has come inform it (``rho_max`` slightly above 1: the hand may go a
little past a primitive's mean end point, not twice as far). Given ``rho``,
``y ~ N(y0 + rho (mu_k - y0), rho^2 (S_k + tau^2 I) + sigma^2 I)``.

**Demonstrated bend.** A partner who follows the robot (the demonstrations) does not reach
straight: the hand first moves forward, then up. A second hypothesis therefore has the hand
on the primitive's own prior path, at an unknown phase (uniform grid over ``[0, 1]``, again
any timing): ``y - y0 ~ N(m_k(phi) - m_k(0), C_k(phi) + 2 sigma^2 I)``, ``m_k, C_k`` the prior
mean and covariance of the displacement from phase 0 (weight prior). The likelihood is the
mixture ``(1 - w) straight + w demonstrated`` (``demo_path_weight``): a path that only one
primitive's straight line or demonstrated path explains is evidence for it; the first,
forward movement every demonstration shares is not.

**Arrival.** A reach ends when the hand stops: once the caller reports the hand *arrived*
(moved away from ``y0`` and still again), both hypotheses keep only their ends, progress
``rho >= arrived_progress`` and the phases where the primitive's mean displacement has
covered ``arrived_progress`` of its final length. A stopped hand on the way of another
primitive's demonstrated path (where it would still be moving) is then no evidence for it.

**Evidence.** Successive samples of one reach are not independent views of the primitive
(they are one path), so the score is the log-likelihood of the *current* displacement only
(a snapshot), not a sum over samples: ``log P(k | y0, y_t) = log pi_k + log p_k(y_t | y0) +
const``. The caller smooths the snapshot (a short moving average of the samples) against
tracking noise.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .model import BipModel

__all__ = ['ReachConfig', 'ReachLikelihood', 'end_point_prior', 'displacement_prior']


@dataclass(frozen=True)
class ReachConfig:
    """Noise and progress grid of :class:`ReachLikelihood` (module doc); lengths in m."""

    observation_std_m: float = 0.01      # sigma: tracking noise of a (smoothed) sample
    goal_std_m: float = 0.02             # tau: partners' end points and bend beyond the prior
    rho_max: float = 1.15                # progress grid [0, rho_max]
    n_rho: int = 47                      # grid points
    demo_path_weight: float = 0.25       # w: weight of the demonstrated-path hypothesis
    n_phase: int = 41                    # its phase grid over [0, 1]
    arrived_progress: float = 0.9        # an arrived hand is at least this far along

    def validate(self) -> None:
        if not (self.observation_std_m > 0 and self.goal_std_m >= 0):
            raise ValueError('observation_std_m must be > 0 and goal_std_m >= 0')
        if not (self.rho_max >= 1.0 and int(self.n_rho) >= 2):
            raise ValueError('rho_max must be >= 1 and n_rho >= 2')
        if not (0.0 <= self.demo_path_weight <= 1.0 and int(self.n_phase) >= 2):
            raise ValueError('demo_path_weight must lie in [0, 1] and n_phase be >= 2')


def end_point_prior(model: BipModel) -> tuple[np.ndarray, np.ndarray]:
    """``(mean (D_o,), covariance (D_o, D_o))`` of the observed DoFs at phase 1 under the
    model's weight prior, in data units."""
    obs = np.asarray(model.observed_idx, int)
    H = _observed_rows(model, 1.0)
    z_mean = H @ model.mean_w
    z_cov = H @ model.cov_w @ H.T
    s = model.scale[obs]
    return model.offset[obs] + s * z_mean, z_cov * np.outer(s, s)


def _observed_rows(model: BipModel, phase: float) -> np.ndarray:
    """``(D_o, B)``: the observed DoFs (scaled) as linear maps of the weights at ``phase``."""
    obs = np.asarray(model.observed_idx, int)
    slices = model.weight_slices()
    H = np.zeros((obs.size, model.n_weights))
    for r, d in enumerate(obs):
        H[r, slices[d]] = np.asarray(model.bases[d].values(np.array([phase]))).reshape(-1)
    return H


def displacement_prior(model: BipModel, phases: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(means (P, D_o), covariances (P, D_o, D_o))`` of the observed DoFs' displacement
    from phase 0 to each of ``phases`` under the model's weight prior, in data units."""
    s = model.scale[np.asarray(model.observed_idx, int)]
    h0 = _observed_rows(model, 0.0)
    means, covs = [], []
    for ph in np.asarray(phases, float):
        G = _observed_rows(model, float(ph)) - h0
        means.append(s * (G @ model.mean_w))
        covs.append((G @ model.cov_w @ G.T) * np.outer(s, s))
    return np.array(means), np.array(covs)


class ReachLikelihood:
    """``log p_k(y | y0)`` of every primitive's end point (module doc), vectorised over a
    progress grid by diagonalising each ``S_k + tau^2 I`` once."""

    def __init__(self, end_means: Sequence[np.ndarray], end_covs: Sequence[np.ndarray],
                 config: ReachConfig | None = None,
                 paths: Sequence[tuple[np.ndarray, np.ndarray]] | None = None) -> None:
        """``paths``: per primitive the :func:`displacement_prior` on the phase grid (the
        demonstrated-path hypothesis); None: straight reaches only."""
        self.config = config or ReachConfig()
        self.config.validate()
        self.means = np.asarray(end_means, float)                  # (K, D)
        covs = np.asarray(end_covs, float)                         # (K, D, D)
        d = self.means.shape[1]
        tau2 = self.config.goal_std_m ** 2
        vals, vecs = np.linalg.eigh(covs + tau2 * np.eye(d))
        self._vals = np.maximum(vals, 0.0)                         # (K, D)
        self._vecs = vecs                                          # (K, D, D) columns
        self.rho = np.linspace(0.0, self.config.rho_max, int(self.config.n_rho))
        self._log_w = -np.log(self.rho.size)                       # uniform over the grid
        self._paths = None
        if paths is not None and self.config.demo_path_weight > 0:
            m = np.array([p[0] for p in paths])                        # (K, P, D)
            c = np.array([p[1] for p in paths]) \
                + 2 * self.config.observation_std_m ** 2 * np.eye(d)   # (K, P, D, D)
            self._paths = (m, np.linalg.inv(c), np.linalg.slogdet(c)[1])
            length = np.linalg.norm(m, axis=2)                         # (K, P)
            self._path_end = length >= self.config.arrived_progress * length[:, -1:]

    @classmethod
    def from_models(cls, models: Sequence[BipModel], config: ReachConfig | None = None
                    ) -> 'ReachLikelihood':
        config = config or ReachConfig()
        prior = [end_point_prior(m) for m in models]
        phases = np.linspace(0.0, 1.0, int(config.n_phase))
        paths = [displacement_prior(m, phases) for m in models]
        return cls([p[0] for p in prior], [p[1] for p in prior], config, paths)

    def log_likelihood(self, y: np.ndarray, y0: np.ndarray, arrived: bool = False
                       ) -> np.ndarray:
        """``(K,)`` log density of the hand at ``y`` after a start at ``y0`` (data units);
        ``arrived``: the hand has stopped at the end of its reach (module doc)."""
        y = np.asarray(y, float).reshape(-1)
        y0 = np.asarray(y0, float).reshape(-1)
        # in each primitive's eigenbasis: displacement and the way to its mean end point
        delta = np.einsum('kdj,d->kj', self._vecs, y - y0)                 # (K, D)
        way = np.einsum('kdj,kd->kj', self._vecs, self.means - y0)         # (K, D)
        r = self.rho[:, None, None]                                       # (R, 1, 1)
        var = r ** 2 * self._vals[None] + self.config.observation_std_m ** 2  # (R, K, D)
        res = delta[None] - r * way[None]                                 # (R, K, D)
        ll = -0.5 * (res ** 2 / var + np.log(2.0 * np.pi * var)).sum(-1)  # (R, K)
        if arrived:
            keep = self.rho >= self.config.arrived_progress
            straight = _logsumexp0(ll[keep]) - np.log(keep.sum())
        else:
            straight = _logsumexp0(ll) + self._log_w
        if self._paths is None:
            return straight
        m, inv, logdet = self._paths
        res = (y - y0)[None, None] - m                                    # (K, P, D)
        maha = np.einsum('kpi,kpij,kpj->kp', res, inv, res)
        lp = -0.5 * (maha + logdet + y.size * np.log(2.0 * np.pi))        # (K, P)
        if arrived:
            lp = np.where(self._path_end, lp, -np.inf)
            demo = _logsumexp0(lp.T) - np.log(self._path_end.sum(1))
        else:
            demo = _logsumexp0(lp.T) - np.log(lp.shape[1])
        w = self.config.demo_path_weight
        both = np.stack([straight + np.log1p(-w) if w < 1 else np.full_like(straight, -np.inf),
                         demo + np.log(w)])
        return _logsumexp0(both)


def _logsumexp0(a: np.ndarray) -> np.ndarray:
    """``log sum exp`` over axis 0."""
    top = a.max(0)
    return top + np.log(np.exp(a - top).sum(0))
