"""The BIP extended Kalman filter over ``s = [phase, phase velocity, weights]`` (paper Eqs. 3-6).

Structure exploited (exact, not an approximation):

* the state splits into an *active* part ``a = [phase, phase velocity, observed weights]``
  and the *controlled* weights ``c``. The transition ``G`` touches only phase and phase
  velocity, and the measurement Jacobian ``H`` (Eq. 5) has non-zero columns only in ``a``:
  the controlled DoFs are not measured at run time, so they are simply absent from ``H``;
* hence every step needs only ``P_aa`` (m x m, m = 2 + observed weights) and the
  cross-covariance ``P_ac`` (m x n_c); an update costs O(m^2 D_o + m n_c D_o) instead of the
  dense O(n^2 D_o) (or O(n^3));
* the controlled block ``P_cc`` never enters an update; it changes only by the low-rank
  terms ``-V V'`` of each update. These are stacked and folded in lazily: into the per-DoF
  diagonal blocks (all a prediction's uncertainty needs) when a rollout asks for its standard
  deviation or the stack reaches ``pending_limit`` columns (so memory stays bounded), and
  into the full ``P_cc`` only when ``FilterConfig.full_covariance`` is set.

The block row ``[P_aa | P_ac]`` is updated as ``-= X_a [X_a; X_c]'`` with ``X = P H' L^-T``
(``S = L L'``): the standard form written as a low-rank downdate, one BLAS call, symmetrised
every 64 updates (the Joseph form for ``P_aa`` is available with ``FilterConfig.joseph``; for
the optimal gain both are identical). The controlled block uses the same ``X_c``. The phase mean is
clipped to [0, 1] and the phase-velocity mean to >= 0 after every step.

Where the prior hand rests (before and after the reach) the phase follows the two rules of
:mod:`bip_ros.core.stillness`: the phase is held (phase velocity reported as 0) until the
partner's hand has moved, then the held observations are replayed with the wait aligned to the
prior's rest before its motion onset (``HeldSamples``); in the end rest, with
the partner's hand still, the phase velocity is at least what reaches phase 1 by the
demonstrations' mean duration after the onset (``FilterConfig.stillness_false_alarm``,
bip_node's ``stillness_false_alarm``; 0: the paper's constant-velocity model everywhere).

The phase process noise is the model's (chosen at training by cross-validation,
``bip_ros.core.tuning``) unless ``FilterConfig.phase_accel_noise`` overrides it; every update
records the predictive log-likelihood of its observation (``last_log_likelihood``).
``FilterConfig.velocity_noise_floor`` (off) scales that noise by ``(v / v_prior)^2``, at least
the floor squared: a tempo that wanders by a share of itself, so faster estimates are less
certain (``bench/velocity_spread.py`` measures what it does to report claim 2).
``FilterConfig.onset_tempo`` (on) measures the partner's own tempo in the first half of the
reach (:class:`bip_ros.core.tempo.OnsetTempo`) and raises the phase velocity to it where
it lies above the filter's 95 % interval: the velocity otherwise stays near the prior's plus
whatever catching up with the reach gave, for fast partners (report claim 2).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg.blas import dgemm
from scipy.linalg.lapack import dpotrf, dtrtri

from .filter_config import (FilterConfig, innovation_log_likelihood, process_noise,
                            resolve_phase_accel_noise)
from .model import BipModel
from .pause import PauseWatch
from .rollout import Rollout, basis_groups, rollout_grid
from .rules import TemporalFilter
from .stillness import HeldSamples, RestRegions, replay_onset, rest_regions
from .tempo import OnsetTempo, tempo_levels


class BipFilter(TemporalFilter):
    """Structured EKF; feed it observed DoFs with :meth:`assimilate`, ask :meth:`rollout`."""

    def __init__(self, model: BipModel, config: FilterConfig | None = None) -> None:
        self.model = model
        self.config = config or FilterConfig()
        self.config.validate()
        m = model
        self._obs = m.observed_idx
        self._ctl = m.controlled_idx
        self._obs_w = m.weight_index(self._obs)      # model weight indices, observed DoFs
        self._ctl_w = m.weight_index(self._ctl)
        self._n_o = self._obs_w.size
        self._n_a = 2 + self._n_o
        self._n_c = self._ctl_w.size
        # DoFs grouped by identical basis, so each basis is evaluated once per phase:
        # (basis, columns among the observed/controlled DoFs, (k, B) weight indices).
        self._obs_groups = basis_groups(m, self._obs)     # indices into the observed weights
        self._ctl_groups = basis_groups(m, self._ctl)     # indices into the controlled weights
        self._ctl_scale, self._ctl_offset = m.scale[self._ctl].copy(), m.offset[self._ctl].copy()
        self._obs_scale, self._obs_offset = m.scale[self._obs].copy(), m.offset[self._obs].copy()
        self._z_off = m.offset[self._obs].copy()
        self._z_inv_scale = 1.0 / m.scale[self._obs]
        n_a = 2 + m.weight_index(self._obs).size
        # Flat indices of each observed DoF's weight block in H (row-major, per group), so
        # np.put can write the basis row into all of them (values repeat cyclically).
        self._obs_update_groups = [
            (b, rows, widx, (rows[:, None] * n_a + 2 + widx).ravel())
            for b, rows, widx in self._obs_groups]
        self._R_diag = m.noise_var[self._obs] * self.config.measurement_noise_scale
        self._R = np.diag(self._R_diag)
        self.phase_accel_noise = resolve_phase_accel_noise(m, self.config.phase_accel_noise)
        self._pending_limit = int(self.config.pending_limit)
        # the stacked low-rank columns, one row each (pages touched only as they fill)
        self._pending = np.empty((self._pending_limit + self._obs.size, self._n_c))
        self._H = np.zeros((self._obs.size, self._n_a))
        self._q_dt, self._q = None, None
        self._obs_end = None                 # d h(1) / d a (_end_score)
        self._rest = self._rest_regions()
        self._tempo_levels = tempo_levels(self._rest) if self.config.onset_tempo else None
        self.reset()

    def _rest_regions(self) -> RestRegions:
        """The still-hand test and the prior's rest regions (bip_ros.core.stillness)."""
        return rest_regions(self.model, self.config.stillness_false_alarm)

    def set_noise(self, phase_accel_noise: float, measurement_noise_scale: float) -> None:
        """New noise settings, used from the next prediction / update on (the state is kept)."""
        from dataclasses import replace
        config = replace(self.config, phase_accel_noise=float(phase_accel_noise),
                         measurement_noise_scale=float(measurement_noise_scale))
        config.validate()
        self.config = config
        self._R_diag = self.model.noise_var[self._obs] * config.measurement_noise_scale
        self._R = np.diag(self._R_diag)
        self.phase_accel_noise = resolve_phase_accel_noise(self.model, config.phase_accel_noise)
        self._q_dt, self._q = None, None
        self._rest = self._rest_regions()
        self._tempo_levels = tempo_levels(self._rest) if config.onset_tempo else None

    # ------------------------------------------------------------------ state
    def reset(self, phase_velocity: float | None = None) -> None:
        """Back to the prior (a new interaction)."""
        m = self.model
        n_a = self._n_a
        # One mean vector [a, c] and one block row [P_aa | P_ac] (C order), so an update
        # touches both with single BLAS calls; the _a/_c names are views into them.
        self._mu = np.empty(n_a + self._n_c)
        self._mu_a, self._mu_c = self._mu[:n_a], self._mu[n_a:]
        self._mu_a[0] = self.config.initial_phase
        self._mu_a[1] = m.phase_velocity_mean if phase_velocity is None else phase_velocity
        self._mu_a[2:] = m.mean_w[self._obs_w]
        self._mu_c[:] = m.mean_w[self._ctl_w]
        self._P_row = np.zeros((n_a, n_a + self._n_c))
        self._P_aa, self._P_ac = self._P_row[:, :n_a], self._P_row[:, n_a:]
        self._P_aa[0, 0] = m.phase_var
        self._P_aa[1, 1] = m.phase_velocity_var
        self._P_aa[2:, 2:] = m.cov_w[np.ix_(self._obs_w, self._obs_w)]
        self._P_ac[2:, :] = m.cov_w[np.ix_(self._obs_w, self._ctl_w)]
        cc = m.cov_w[np.ix_(self._ctl_w, self._ctl_w)]
        self._P_cc = cc.copy() if self.config.full_covariance else None
        # Per-DoF diagonal blocks of P_cc, per basis group: (k, B, B) with local indices.
        self._blocks = []
        for _, _, widx in self._ctl_groups:
            self._blocks.append(cc[widx[:, :, None], widx[:, None, :]].copy())
        self._pending_cols = 0
        self.n_updates = 0
        self.time = 0.0
        self._innovation: tuple[np.ndarray, np.ndarray] | None = None   # (r, L), last update
        # waiting for the partner's hand to move (bip_ros.core.stillness): phase held
        self.waiting = self._rest.enabled and self._rest.onset_phase > self._mu_a[0]
        self._held = HeldSamples(self._rest.test) if self.waiting else None
        self._tempo: OnsetTempo | None = None       # measuring the partner's tempo
        # stopped in the reach (pause.PauseWatch): phase held, velocity reported 0
        self._pause = (PauseWatch(self._rest)
                       if self._rest.enabled and self.config.pause_hold else None)
        self._end_ref: np.ndarray | None = None     # the hand where it last moved, end rest
        self._end_still = False                     # ... and it has not moved since
        self._t_end = self._rest.end_time(0.0, float(self._mu_a[0]), m.phase_velocity_mean)

    @property
    def last_log_likelihood(self) -> float:
        """log N(z; h, S) of the last update's observation (0.0 before the first): from its
        whitened innovation ``r = L^-1 (z - h)`` and ``S = L L'``, computed when asked."""
        return innovation_log_likelihood(self._innovation)

    @property
    def phase_std(self) -> float:
        return math.sqrt(max(self._P_aa[0, 0], 0.0))

    @property
    def phase_velocity_std(self) -> float:
        return math.sqrt(max(self._P_aa[1, 1], 0.0))

    def mean(self) -> np.ndarray:
        """State mean in model order ``[phase, phase velocity, w (DoF-major)]`` (scaled units)."""
        out = np.empty(2 + self.model.n_weights)
        out[:2] = self._mu_a[:2]
        out[2 + self._obs_w] = self._mu_a[2:]
        out[2 + self._ctl_w] = self._mu_c
        return out

    def covariance(self) -> np.ndarray:
        """Full state covariance in model order; needs ``FilterConfig.full_covariance``."""
        if self._P_cc is None:
            raise RuntimeError('covariance() needs FilterConfig(full_covariance=True)')
        self._fold_pending()
        n = 2 + self.model.n_weights
        a_idx = np.concatenate([[0, 1], 2 + self._obs_w])
        c_idx = 2 + self._ctl_w
        P = np.empty((n, n))
        P[np.ix_(a_idx, a_idx)] = self._P_aa
        P[np.ix_(a_idx, c_idx)] = self._P_ac
        P[np.ix_(c_idx, a_idx)] = self._P_ac.T
        P[np.ix_(c_idx, c_idx)] = self._P_cc
        return P

    # ------------------------------------------------------------------ filtering
    def predict(self, dt: float) -> None:
        """Propagate by ``dt`` seconds with the constant-velocity phase model (Eq. 3-4)."""
        if not (math.isfinite(dt) and dt >= 0):
            raise ValueError(f'dt must be a finite number >= 0, got {dt}')
        if dt == 0:
            return
        if self.waiting or self.paused:      # the phase is held until the hand moves
            self.time += dt
            return
        mu, P = self._mu_a, self._P_aa
        mu[0] += dt * mu[1]
        row = self._P_row
        row[0, :] += dt * row[1, :]          # G on the left: P_aa and P_ac rows at once
        P[:, 0] += dt * P[:, 1]              # G' on the right: P_aa only
        if dt != self._q_dt:
            self._q_dt, self._q = dt, process_noise(dt, self.phase_accel_noise)
        floor = self.config.velocity_noise_floor
        if floor is None:
            P[:2, :2] += self._q
        else:                                # noise std proportional to the velocity
            r = max(float(mu[1]) / self.model.phase_velocity_mean, floor)
            P[:2, :2] += (r * r) * self._q
        self.time += dt                      # the end-rest floor at the new clock
        self._clip()

    def _head(self) -> np.ndarray:
        """The mean vector the rules read, phase and phase velocity first."""
        return self._mu_a

    def _update(self, y: np.ndarray, known_phase: bool) -> None:
        """The EKF update with a checked observation; ``known_phase``: the phase column of
        ``H`` is zero (the weights learn; phase and velocity stay while uncorrelated)."""
        z = (y - self._z_off) * self._z_inv_scale
        mu = self._mu_a
        H = self._H
        phase = float(mu[0])
        h = np.empty(self._obs.size)
        w_obs = mu[2:]
        for basis, rows, widx, flat in self._obs_update_groups:
            v, dv = basis.values_and_derivatives(phase)
            w = w_obs[widx]                                  # (k, B)
            h[rows] = w @ v
            H[rows, 0] = w @ dv
            np.put(H, flat, v)                               # v into each row's weight block
        if known_phase:
            H[:, 0] = 0.0
        n_a = self._n_a
        PHt = (H @ self._P_row).T            # (n_a + n_c, D_o): [P_aa; P_ca] H'
        S = H @ PHt[:n_a] + self._R
        # S = L L'; with X = PHt L^-T the gain is K = X L^-1 and K S K' = X X'.
        L, info = dpotrf(S, lower=1, clean=1)
        if info != 0:
            raise np.linalg.LinAlgError('innovation covariance is not positive definite')
        Linv, _ = dtrtri(L, lower=1)
        X = PHt @ Linv.T
        r = Linv @ (z - h)                   # whitened innovation
        self._mu += X @ r
        self._innovation = (r, L)
        Xa, Xc = X[:n_a], X[n_a:]
        if self.config.joseph:
            Ka = Xa @ Linv
            A = -Ka @ H
            A.flat[::n_a + 1] += 1.0
            P = A @ self._P_aa @ A.T + (Ka * self._R_diag) @ Ka.T
            self._P_aa[...] = 0.5 * (P + P.T)
            self._P_ac -= Xa @ Xc.T
        else:
            # Standard form as a low-rank downdate of the whole block row, in place:
            # [P_aa | P_ac] -= Xa [Xa; Xc]' (done on the F-ordered transpose view).
            dgemm(-1.0, X, Xa, beta=1.0, c=self._P_row.T, trans_b=1, overwrite_c=1)
            if self.n_updates % 64 == 0:
                P = self._P_aa
                P[...] = 0.5 * (P + P.T)
        k = self._pending_cols
        self._pending_cols = k + Xc.shape[1]
        self._pending[k:self._pending_cols] = Xc.T
        if self._pending_cols >= self._pending_limit:
            self._fold_pending()
        self._clip()
        self.n_updates += 1

    def assimilate(self, y_obs: np.ndarray, dt: float) -> None:
        """Predict by ``dt`` seconds, then update with one observation."""
        self.predict(dt)
        self.update(y_obs)

    def _end_score(self, y: np.ndarray) -> float:
        """Squared distance of ``y`` (data units) from the predicted hand at phase 1, whitened
        by its posterior covariance (observed weights) plus the observation noise
        (:class:`bip_ros.core.pause.PauseWatch`: has the partner arrived?)."""
        if self._obs_end is None:            # the basis rows at phase 1, as d h(1) / d a
            self._obs_end = np.zeros((self._obs.size, self._n_a))
            for basis, rows, widx in self._obs_groups:
                v1 = basis.values(np.ones(1))[0]
                for r, ix in zip(rows, widx):
                    self._obs_end[r, 2 + ix] = v1
        J = self._obs_end
        e = (np.asarray(y, float) - self._z_off) * self._z_inv_scale - J @ self._mu_a
        S = J @ self._P_aa @ J.T + self._R
        return float(e @ np.linalg.solve(S, e))

    def _start_at_onset(self) -> None:
        """The hand has moved: replay the held observations (:meth:`HeldSamples.replay`:
        the wait beyond the prior's rest at the initial phase, the rest in real time through
        predict / update); after a wait that long, the phase is at least the onset phase and
        the velocity (mean and variance) at least the prior's. Then go on with the onset
        observation."""
        mu, v0 = self._mu_a, self.model.phase_velocity_mean
        long_wait, onset = replay_onset(self, self._rest, v0)
        if long_wait:
            mu[0], mu[1] = max(mu[0], onset), max(mu[1], v0)
            grow = self.model.phase_velocity_var - self._P_aa[1, 1]
            if grow > 0:                       # + grow e_v e_v': stays positive definite
                self._P_aa[1, 1] += grow
        self._t_end = self._rest.end_time(self.time, float(mu[0]), v0)

    def _clip(self) -> None:
        mu = self._mu_a
        if mu[0] < 0.0:
            mu[0] = 0.0
        elif mu[0] > 1.0:
            mu[0] = 1.0
        if mu[1] < self.config.min_phase_velocity:
            mu[1] = self.config.min_phase_velocity
        if self._end_still and mu[0] >= self._rest.rest_phase:   # end rest: the robot finishes
            floor = self._rest.end_velocity(float(mu[0]), self.time, self._t_end)
            if mu[1] < floor:
                mu[1] = floor

    def fold(self) -> None:
        """Bring the controlled covariance block up to date now (e.g. between observations)."""
        self._fold_pending()

    def _fold_pending(self) -> None:
        if not self._pending_cols:
            return
        V = self._pending[:self._pending_cols].T          # (n_c, K): the columns V
        for blocks, (_, _, widx) in zip(self._blocks, self._ctl_groups):
            Vg = V[widx]                                   # (k, B, K)
            blocks -= Vg @ Vg.transpose(0, 2, 1)
            blocks += blocks.transpose(0, 2, 1)
            blocks *= 0.5
        if self._P_cc is not None:
            self._P_cc -= V @ V.T
            self._P_cc = 0.5 * (self._P_cc + self._P_cc.T)
        self._pending_cols = 0

    # ------------------------------------------------------------------ prediction
    def rollout(self, n_samples: int | None = None, time_step: float | None = None,
                lookahead_s: float = 0.0, with_std: bool = False) -> Rollout:
        """Predicted trajectory from the current phase (plus ``lookahead_s``) to phase 1.

        Give either ``n_samples`` (evenly spaced in phase, both ends included) or
        ``time_step`` (seconds; the phase velocity maps phase to time, capped at
        ``config.max_rollout_samples``).
        """
        phases, times = rollout_grid(self.phase, self.phase_velocity, n_samples, time_step,
                                     lookahead_s, int(self.config.max_rollout_samples))
        return self._evaluate(phases, times, with_std)

    def _ctl_w_mat(self, widx: np.ndarray) -> np.ndarray:
        """Controlled weights as a (B, k) matrix; a reshape view when DoFs share one basis."""
        return self._mu_c.reshape(widx.shape).T

    def state_at_phase(self) -> tuple[np.ndarray, np.ndarray]:
        """Predicted (controlled, observed) values at the current phase, data units."""
        r = self._evaluate(np.array([self.phase]), np.zeros(1), False)
        return r.controlled[0], r.observed[0]

    def _evaluate(self, phases: np.ndarray, times: np.ndarray, with_std: bool) -> Rollout:
        n = phases.shape[0]
        ctl = np.empty((n, self._ctl.size)) if len(self._ctl_groups) > 1 else None
        std = np.empty((n, self._ctl.size)) if with_std else None
        if with_std:
            self._fold_pending()
        cache: dict = {}
        for g, (basis, cols, widx) in enumerate(self._ctl_groups):
            Phi = cache.get(basis)
            if Phi is None:
                Phi = cache[basis] = basis.values(phases)        # (n, B)
            # the data-unit scale on the (B, k) weights, not on the (n, k) roll-out
            if len(self._ctl_groups) == 1:
                ctl = Phi @ (self._ctl_w_mat(widx) * self._ctl_scale)   # columns in order
            else:
                ctl[:, cols] = Phi @ (self._mu_c[widx].T * self._ctl_scale[cols])
            if with_std:
                var = np.einsum('nb,kbc,nc->nk', Phi, self._blocks[g], Phi, optimize=True)
                std[:, cols] = np.sqrt(np.maximum(var, 0.0))
        ctl += self._ctl_offset
        if with_std:
            std *= self._ctl_scale
        w_obs = self._mu_a[2:].copy()         # the observed roll-out, when asked (display)
        return Rollout(phases=phases, times=times, controlled=ctl, controlled_std=std,
                       observed=lambda: self._observed_rollout(phases, w_obs, cache))

    def _observed_rollout(self, phases: np.ndarray, w_obs: np.ndarray,
                          cache: dict) -> np.ndarray:
        """The predicted observed DoFs (data units) at ``phases`` under weights ``w_obs``;
        ``cache``: basis matrices at ``phases`` already computed, by basis."""
        if len(self._obs_groups) == 1:
            basis, _, widx = self._obs_groups[0]
            Phi = cache.get(basis)
            obs = (Phi if Phi is not None else basis.values(phases)) @ (w_obs[widx].T
                                                                       * self._obs_scale)
        else:
            obs = np.empty((phases.shape[0], self._obs.size))
            for basis, cols, widx in self._obs_groups:
                Phi = cache.get(basis)
                if Phi is None:
                    Phi = cache[basis] = basis.values(phases)
                obs[:, cols] = Phi @ (w_obs[widx].T * self._obs_scale[cols])
        obs += self._obs_offset
        return obs

