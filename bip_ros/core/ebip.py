"""Ensemble BIP (eBIP): the ensemble Kalman filter form of BIP (Campbell, Stepputtis & Ben Amor,
RSS 2019), with the public interface of :class:`bip_ros.core.filter.BipFilter`.

The state ``s = [phase, phase velocity, w]`` is represented by ``E`` members (rows of one
``(E, 2 + n_weights)`` matrix, columns ``[phase, velocity, observed weights, controlled
weights]``):

* **initial members**: the weights are drawn from the demonstrations -- resampled rows of
  ``demo_weights`` when given (plus ``EnsembleConfig.jitter`` x the prior std of regularising
  noise), else drawn from the model's prior ``N(mean_w, cov_w)``, the demonstrations' fitted
  distribution (a model file does not carry the raw weights); the draws are re-centred so the
  ensemble mean is the prior mean exactly. Phase and phase velocity are prior samples.
* **propagation**: every member follows the constant-velocity phase model (paper Eqs. 3-4)
  with its own draw of the discrete white-noise-acceleration process noise.
* **update**: no Jacobian. The ensemble's predicted observations ``h(s_i)`` give the
  cross-covariance ``P_xy`` and ``S = P_yy + R``; the mean moves by ``K (z - mean h)`` with
  ``K = P_xy S^-1``. The deviations are transformed deterministically (``form='sqrt'``,
  the default): the symmetric ensemble-transform square root ``A <- (I + Y'Y)^-1/2 A`` with
  ``Y = R^-1/2 Y_dev' / sqrt(E - 1)`` (ETKF, Hunt et al. 2007), computed through the thin SVD
  of the ``D_o x E`` matrix ``Y`` (rank <= D_o), so it costs ``O(E D_o n)`` like the mean
  update. It gives the Kalman posterior covariance exactly for a linear observation model,
  keeps the ensemble mean, and -- unlike perturbed observations (``form='perturbed'``,
  Burgers et al. 1998, kept for comparison) -- adds no sampling noise per update, which
  matters with a small ensemble fed 30 observations a second.

The still-hand rules of :mod:`bip_ros.core.stillness` apply as in the EKF: while waiting for
the hand to move nothing is propagated and the mean phase velocity reads 0; at the onset the
held observations are replayed (:class:`bip_ros.core.stillness.HeldSamples`); in the end rest,
with the hand still, every member's velocity is at least the EKF's floor
(:meth:`bip_ros.core.stillness.RestRegions.end_velocity`).

Phases are clipped to [0, 1] and phase velocities to ``>= min_phase_velocity`` per member
after every step (the EKF clips its mean the same way). Everything random comes from one
``numpy.random.Generator`` seeded with ``EnsembleConfig.seed`` at every :meth:`reset`, so a
replay is deterministic under a seed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import solve_triangular
from scipy.linalg.blas import dgemm

from bip_ros.params import node_spec

from .filter_config import (check_shared_fields, default_stillness_false_alarm,
                            innovation_log_likelihood, process_noise, resolve_phase_accel_noise)
from .model import BipModel
from .pause import PauseWatch
from .rollout import Rollout, basis_groups, rollout_grid
from .rules import TemporalFilter
from .stillness import HeldSamples, replay_onset, rest_regions
from .tempo import OnsetTempo, tempo_levels

__all__ = ['EnsembleConfig', 'EnsembleBipFilter', 'DEFAULT_ENSEMBLE_SIZE']

#: the shipped ensemble size, bip_node's ``ensemble_size`` (``bip_ros.params.nodes.bip_node``):
#: <= 1 ms per update + roll-out at the paper's size (bench/filter_speed.py)
DEFAULT_ENSEMBLE_SIZE: int = node_spec('bip_node')['ensemble_size'].default
FORMS = ('sqrt', 'perturbed')


@dataclass
class EnsembleConfig:
    """Run-time knobs of the ensemble filter; the first five mean what they mean in
    :class:`bip_ros.core.filter_config.FilterConfig`."""

    # white-noise phase acceleration spectral density (1/s^3); None or negative: the model's
    phase_accel_noise: float | None = None
    measurement_noise_scale: float = 1.0  # multiplies the model's per-DoF noise variances
    initial_phase: float = 0.0
    max_rollout_samples: int = 2000       # cap of a rollout by time step when phase velocity ~ 0
    min_phase_velocity: float = 0.0       # every member's phase velocity is kept >= this (1/s)
    ensemble_size: int = DEFAULT_ENSEMBLE_SIZE
    seed: int = 0
    form: str = 'sqrt'                    # 'sqrt' (ETKF transform) or 'perturbed' observations
    jitter: float = 0.0                   # regularising weight noise (x prior std) on demo draws
    stillness_false_alarm: float = field(default_factory=lambda: default_stillness_false_alarm())
    # hold the phase while the hand is stopped in the reach (pause.PauseWatch; a stop
    # where the posterior predicts the reach's end is an arrival, not a pause, and one the
    # prior's own observed hand makes while the interaction goes on is no pause either,
    # nor a still hand whose last move was already slower than the filter's pace)
    pause_hold: bool = True
    onset_tempo: bool = True              # as FilterConfig.onset_tempo (tempo.OnsetTempo)

    def validate(self) -> None:
        check_shared_fields(self, 'ensemble config', ('jitter',))
        if int(self.ensemble_size) < 2:
            raise ValueError(f'ensemble_size must be >= 2, got {self.ensemble_size}')
        if self.form not in FORMS:
            raise ValueError(f'ensemble form must be one of {", ".join(FORMS)}, got {self.form!r}')


class EnsembleBipFilter(TemporalFilter):
    """eBIP; the same calls as ``BipFilter``: :meth:`assimilate`, :meth:`rollout`, ..."""

    def __init__(self, model: BipModel, config: EnsembleConfig | None = None,
                 demo_weights: np.ndarray | None = None) -> None:
        self.model = model
        self.config = config or EnsembleConfig()
        self.phase_accel_noise = resolve_phase_accel_noise(model, self.config.phase_accel_noise)
        self.config.validate()
        m = model
        self._E = int(self.config.ensemble_size)
        self._obs, self._ctl = m.observed_idx, m.controlled_idx
        self._obs_w, self._ctl_w = m.weight_index(self._obs), m.weight_index(self._ctl)
        self._n_a = 2 + self._obs_w.size
        self._order = np.concatenate([self._obs_w, self._ctl_w])   # member column -> model weight
        self._obs_groups = basis_groups(m, self._obs)
        self._ctl_groups = basis_groups(m, self._ctl)
        self._z_off = m.offset[self._obs].copy()
        self._z_inv_scale = 1.0 / m.scale[self._obs]
        self._R_diag = m.noise_var[self._obs] * self.config.measurement_noise_scale
        self._R_isqrt = 1.0 / np.sqrt(self._R_diag)
        if demo_weights is not None:
            demo_weights = np.asarray(demo_weights, dtype=float)
            if demo_weights.ndim != 2 or demo_weights.shape[1] != m.n_weights:
                raise ValueError(f'demo_weights must be (N, {m.n_weights}), got '
                                 f'{demo_weights.shape}')
        self._demo_w = demo_weights
        self._q_dt, self._q_chol = None, None
        self._rest = self._rest_regions()
        self._tempo_levels = tempo_levels(self._rest) if self.config.onset_tempo else None
        self.reset()

    def _rest_regions(self):
        return rest_regions(self.model, self.config.stillness_false_alarm)

    # ------------------------------------------------------------------ state
    # The members are kept as their mean ``_mu (n,)`` and deviations ``_A (E, n)`` (rows sum
    # to zero), so a step touches the big matrix only through BLAS calls: one (D_o + 1) x E
    # by E x n product and one in-place rank-D_o update per observation.

    def set_noise(self, phase_accel_noise: float, measurement_noise_scale: float) -> None:
        """New noise settings, used from the next prediction / update on (the ensemble is
        kept); the same call as :meth:`BipFilter.set_noise`."""
        from dataclasses import replace
        config = replace(self.config, phase_accel_noise=float(phase_accel_noise),
                         measurement_noise_scale=float(measurement_noise_scale))
        config.validate()
        self.config = config
        self.phase_accel_noise = resolve_phase_accel_noise(self.model, config.phase_accel_noise)
        self._R_diag = self.model.noise_var[self._obs] * config.measurement_noise_scale
        self._R_isqrt = 1.0 / np.sqrt(self._R_diag)
        self._q_dt, self._q_chol = None, None
        self._rest = self._rest_regions()
        self._tempo_levels = tempo_levels(self._rest) if self.config.onset_tempo else None

    def reset(self, phase_velocity: float | None = None) -> None:
        """Back to the prior (a new interaction): the same members for the same seed."""
        m, cfg, E = self.model, self.config, self._E
        self._rng = np.random.default_rng(int(cfg.seed))
        rng = self._rng
        W = self._draw_weights(rng)                            # (E, n_weights), model order
        X = np.empty((E, 2 + m.n_weights))
        pv = m.phase_velocity_mean if phase_velocity is None else float(phase_velocity)
        X[:, 0] = cfg.initial_phase + math.sqrt(m.phase_var) * rng.standard_normal(E)
        X[:, 1] = pv + math.sqrt(m.phase_velocity_var) * rng.standard_normal(E)
        X[:, 2:] = W[:, self._order]
        self._mu = X.mean(axis=0)
        X -= self._mu
        self._A = X
        self.waiting = self._rest.enabled and self._rest.onset_phase > self._mu[0]
        self._held = HeldSamples(self._rest.test) if self.waiting else None
        self._tempo: OnsetTempo | None = None       # measuring the partner's tempo
        # stopped in the reach (pause.PauseWatch): phase held, velocity reported 0
        self._pause = (PauseWatch(self._rest)
                       if self._rest.enabled and self.config.pause_hold else None)
        self._end_ref: np.ndarray | None = None
        self._end_still = False
        self.time = 0.0
        self._t_end = self._rest.end_time(0.0, float(self._mu[0]), m.phase_velocity_mean)
        self._clip()
        self.n_updates = 0
        self.time = 0.0
        self._innovation: tuple[np.ndarray, np.ndarray] | None = None   # (z - h, S), last

    def _draw_weights(self, rng: np.random.Generator) -> np.ndarray:
        m, E = self.model, self._E
        if self._demo_w is not None:
            rows = self._demo_w[rng.integers(0, self._demo_w.shape[0], size=E)]
            if self.config.jitter > 0:
                std = np.sqrt(np.diag(m.cov_w))
                rows = rows + self.config.jitter * std * rng.standard_normal(rows.shape)
            return rows
        L = np.linalg.cholesky(m.cov_w)
        W = rng.standard_normal((E, m.n_weights)) @ L.T
        W -= W.mean(axis=0)                     # re-centred: the ensemble mean is the prior mean
        return W + m.mean_w

    @property
    def ensemble_size(self) -> int:
        return self._E

    @property
    def members(self) -> np.ndarray:
        """The members ``(E, 2 + n_weights)`` in model order (a copy)."""
        out = np.empty_like(self._A)
        out[:, :2] = self._A[:, :2] + self._mu[:2]
        out[:, 2 + self._order] = self._A[:, 2:] + self._mu[2:]
        return out

    def set_members(self, members: np.ndarray) -> None:
        """Replace the ensemble by ``members (E, 2 + n_weights)``, model order (tests, warm starts)."""
        members = np.asarray(members, dtype=float)
        if members.shape != self._A.shape:
            raise ValueError(f'members must be {self._A.shape}, got {members.shape}')
        X = np.empty_like(members)
        X[:, :2] = members[:, :2]
        X[:, 2:] = members[:, 2 + self._order]
        self._mu = X.mean(axis=0)
        self._A = X - self._mu
        self._clip()

    @property
    def last_log_likelihood(self) -> float:
        """log N(z; h, S) of the last update's observation (0.0 before the first), ``h`` and
        ``S`` the mean and covariance of the members' predicted observations plus the
        observation noise (the ensemble's predictive density), computed when asked."""
        if self._innovation is None:
            return 0.0
        e, S = self._innovation
        L = np.linalg.cholesky(S)
        return innovation_log_likelihood((solve_triangular(L, e, lower=True), L))

    @property
    def phase_std(self) -> float:
        a = self._A[:, 0]
        return math.sqrt(float(a @ a) / (self._E - 1))

    @property
    def phase_velocity_std(self) -> float:
        a = self._A[:, 1]
        return math.sqrt(float(a @ a) / (self._E - 1))

    def mean(self) -> np.ndarray:
        """Ensemble mean in model order ``[phase, phase velocity, w (DoF-major)]``."""
        out = np.empty_like(self._mu)
        out[:2] = self._mu[:2]
        out[2 + self._order] = self._mu[2:]
        return out

    def covariance(self) -> np.ndarray:
        """Ensemble covariance in model order (``(E - 1)`` normalised)."""
        return np.cov(self.members, rowvar=False)

    def fold(self) -> None:
        """Nothing to fold (``BipFilter`` interface)."""

    # ------------------------------------------------------------------ filtering
    def predict(self, dt: float) -> None:
        """Propagate every member by ``dt`` seconds (constant velocity + process noise)."""
        if not (math.isfinite(dt) and dt >= 0):
            raise ValueError(f'dt must be a finite number >= 0, got {dt}')
        if dt == 0:
            return
        if self.waiting or self.paused:      # the phase is held until the hand moves
            self.time += dt
            return
        mu, A = self._mu, self._A
        mu[0] += dt * mu[1]
        A[:, 0] += dt * A[:, 1]
        q = self.phase_accel_noise
        if q > 0:
            if dt != self._q_dt:
                self._q_dt = dt
                self._q_chol = np.linalg.cholesky(process_noise(dt, q))
            noise = self._rng.standard_normal((self._E, 2)) @ self._q_chol.T
            mean = noise.mean(axis=0)
            mu[:2] += mean
            A[:, :2] += noise - mean
        self.time += dt                      # the end-rest floor at the new clock
        self._clip()

    def _predicted_observations(self) -> np.ndarray:
        """``h(s_i)`` of every member, scaled units ``(E, D_o)``."""
        act = self._A[:, :self._n_a] + self._mu[:self._n_a]      # (E, 2 + observed weights)
        h = np.empty((self._E, self._obs.size))
        phases = act[:, 0]
        w_obs = act[:, 2:]
        for basis, rows, widx in self._obs_groups:
            V = basis.values(phases)                              # (E, B)
            h[:, rows] = np.einsum('eb,ekb->ek', V, w_obs[:, widx])
        return h

    def _head(self) -> np.ndarray:
        """The mean vector the rules read, phase and phase velocity first."""
        return self._mu

    def _update(self, y: np.ndarray, at_start: bool) -> None:
        """The ensemble update with a checked observation; ``at_start``: every member's
        phase and velocity are kept (the weights learn)."""
        held = (self._mu[:2].copy(), self._A[:, :2].copy()) if at_start else None
        z = (y - self._z_off) * self._z_inv_scale
        A, E = self._A, self._E
        h = self._predicted_observations()
        h_mean = h.mean(axis=0)
        Yd = h - h_mean                                           # (E, D_o)
        S = Yd.T @ Yd / (E - 1) + np.diag(self._R_diag)
        self._innovation = (z - h_mean, S)
        if self.config.form == 'perturbed':
            eps = self._rng.standard_normal(Yd.shape) * np.sqrt(self._R_diag)
            innov = (z + eps) - h                                 # each member's own innovation
            KT = np.linalg.solve(S, Yd.T @ A) / (E - 1)           # K' = S^-1 P_yx, (D_o, n)
            i_mean = innov.mean(axis=0)
            self._mu += i_mean @ KT
            dgemm(1.0, KT, innov - i_mean, beta=1.0, c=A.T, trans_a=1, trans_b=1,
                  overwrite_c=1)                                  # A += (innov - mean) K'
        else:
            # (I + Y'Y)^-1/2 - I = Y' U f(L) U' Y with Y Y' = U L U' (D_o x D_o) and
            # f(l) = ((1 + l)^-1/2 - 1) / l, bounded (-1/2 at l = 0): no SVD of Y needed.
            YB = np.empty((Yd.shape[1] + 1, E))
            YB[0] = Yd @ np.linalg.solve(S, z - h_mean) / (E - 1)  # K (z - mean h) = A' c
            Yt = YB[1:]
            np.multiply(Yd.T, self._R_isqrt[:, None] / math.sqrt(E - 1), out=Yt)  # (D_o, E)
            lam, U = np.linalg.eigh(Yt @ Yt.T)
            lam = np.maximum(lam, 0.0)
            f = np.where(lam > 1e-12, (1.0 / np.sqrt(1.0 + lam) - 1.0) / np.maximum(lam, 1e-300),
                         -0.5)
            B = YB @ A                                            # one pass over A
            self._mu += B[0]
            B = (U * f) @ (U.T @ B[1:])
            dgemm(1.0, B, Yt, beta=1.0, c=A.T, trans_a=1, overwrite_c=1)  # A += Y' B
        self.n_updates += 1
        if self.n_updates % 64 == 0:
            A -= A.mean(axis=0)                                   # round-off: rows sum to 0
        if held is not None:
            self._mu[:2], A[:, :2] = held
        self._clip()

    def assimilate(self, y_obs: np.ndarray, dt: float) -> None:
        """Predict by ``dt`` seconds, then update with one observation."""
        self.predict(dt)
        self.update(y_obs)

    def _end_score(self, y: np.ndarray) -> float:
        """Squared distance of ``y`` (data units) from the ensemble's mean hand at phase 1,
        whitened by the members' spread there plus the observation noise
        (:class:`bip_ros.core.pause.PauseWatch`: has the partner arrived?)."""
        w_obs = self._A[:, 2:self._n_a] + self._mu[2:self._n_a]       # (E, observed weights)
        h = np.empty((self._E, self._obs.size))
        for basis, rows, widx in self._obs_groups:
            h[:, rows] = np.einsum('b,ekb->ek', basis.values(np.ones(1))[0], w_obs[:, widx])
        mean = h.mean(axis=0)
        d = h - mean
        S = d.T @ d / (self._E - 1) + np.diag(self._R_diag)
        e = (np.asarray(y, float) - self._z_off) * self._z_inv_scale - mean
        return float(e @ np.linalg.solve(S, e))

    def _start_at_onset(self) -> None:
        """As :meth:`BipFilter._start_at_onset`: replay the held observations."""
        mu, v0 = self._mu, self.model.phase_velocity_mean
        long_wait, onset = replay_onset(self, self._rest, v0)
        if long_wait:
            mu[0], mu[1] = max(mu[0], onset), max(mu[1], v0)
            sd, sd0 = self.phase_velocity_std, math.sqrt(self.model.phase_velocity_var)
            if 0 < sd < sd0:
                self._A[:, 1] *= sd0 / sd
        self._t_end = self._rest.end_time(self.time, float(mu[0]), v0)

    def _clip(self) -> None:
        """Every member's phase into [0, 1], phase velocity to >= min_phase_velocity, and in
        the end rest with the hand still to >= what reaches phase 1 by the deadline
        (:meth:`bip_ros.core.stillness.RestRegions.end_velocity`)."""
        mu, A = self._mu, self._A
        P = A[:, :2] + mu[:2]
        lo = P.min(axis=0)
        hi = P[:, 0].max()
        rest = self._end_still and hi >= self._rest.rest_phase
        if lo[0] >= 0.0 and lo[1] >= self.config.min_phase_velocity and hi <= 1.0 and not rest:
            return
        np.clip(P[:, 0], 0.0, 1.0, out=P[:, 0])
        np.maximum(P[:, 1], self.config.min_phase_velocity, out=P[:, 1])
        remaining = self._t_end - self.time
        if rest and remaining > 0:
            there = P[:, 0] >= self._rest.rest_phase
            P[there, 1] = np.maximum(P[there, 1], (1.0 - P[there, 0]) / remaining)
        mu[:2] = P.mean(axis=0)
        A[:, :2] = P - mu[:2]

    # ------------------------------------------------------------------ prediction
    def rollout(self, n_samples: int | None = None, time_step: float | None = None,
                lookahead_s: float = 0.0, with_std: bool = False) -> Rollout:
        """Predicted trajectory of the ensemble mean from the current phase to 1.

        Same arguments and phase/time grid as :meth:`BipFilter.rollout`; ``controlled_std``
        is the ensemble spread of the controlled DoFs at each phase.
        """
        phi, vel = self.phase, self.phase_velocity
        phases, times = rollout_grid(phi, vel, n_samples, time_step, lookahead_s,
                                      int(self.config.max_rollout_samples))
        return self._evaluate(phases, times, with_std)

    def state_at_phase(self) -> tuple[np.ndarray, np.ndarray]:
        """Predicted (controlled, observed) values at the current phase, data units."""
        r = self._evaluate(np.array([self.phase]), np.zeros(1), False)
        return r.controlled[0], r.observed[0]

    def _evaluate(self, phases: np.ndarray, times: np.ndarray, with_std: bool) -> Rollout:
        m, n_a = self.model, self._n_a
        n = phases.shape[0]
        mean_o, mean_c = self._mu[2:n_a], self._mu[n_a:]
        ctl = np.empty((n, self._ctl.size))
        std = np.empty((n, self._ctl.size)) if with_std else None
        cache: dict = {}
        for basis, cols, widx in self._ctl_groups:
            Phi = cache.get(basis)
            if Phi is None:
                Phi = cache[basis] = basis.values(phases)
            ctl[:, cols] = Phi @ mean_c[widx].T
            if with_std:
                D = self._A[:, n_a:][:, widx]                         # (E, k, B)
                blocks = np.einsum('ekb,ekc->kbc', D, D) / (self._E - 1)
                var = np.einsum('nb,kbc,nc->nk', Phi, blocks, Phi, optimize=True)
                std[:, cols] = np.sqrt(np.maximum(var, 0.0))
        ctl = m.offset[self._ctl] + m.scale[self._ctl] * ctl
        if with_std:
            std *= m.scale[self._ctl]
        mean_o = mean_o.copy()                # the observed roll-out, when asked (display)

        def observed() -> np.ndarray:
            obs = np.empty((n, self._obs.size))
            for basis, cols, widx in self._obs_groups:
                Phi = cache.get(basis)
                if Phi is None:
                    Phi = cache[basis] = basis.values(phases)
                obs[:, cols] = Phi @ mean_o[widx].T
            return m.offset[self._obs] + m.scale[self._obs] * obs

        return Rollout(phases=phases, times=times, controlled=ctl, controlled_std=std,
                       observed=observed)
