"""Replay a recorded interaction through the filter and score it (docs/INTERFACES.md), and the
known-phase oracle every filter is held against."""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .filters import AnyConfig, make_filter
from .metrics import checkpoint_counts, phase_error, rmse
from .model import BipModel

CHECKPOINTS = (0.25, 0.5, 0.75, 1.0)


@dataclass
class Trace:
    """Per-sample history of one replay (for plots)."""

    phase: np.ndarray
    phase_velocity: np.ndarray
    phase_std: np.ndarray


def evaluate_sequence(model: BipModel, data: np.ndarray, rate_hz: float = 30.0,
                      predict_rate_hz: float | None = None,
                      config: AnyConfig | None = None,
                      observed_idx: np.ndarray | None = None,
                      kind: str = 'ekf') -> tuple[dict, Trace]:
    """Replay ``data (T, D)`` (model DoF order) one sample at a time; return metrics and a trace.

    A prediction (roll-out of all controlled DoFs over the remaining samples) is made after
    every sample, or ``predict_rate_hz`` times a second; its wall time, including the
    assimilation of the samples since the previous prediction, gives ``update_ms_*``.
    ``kind`` picks the filter (``'ekf'`` or ``'ebip'``, :func:`bip_ros.core.filters.make_filter`).
    """
    data = np.asarray(data, dtype=float)
    T, D = data.shape
    if D != model.n_dof:
        raise ValueError(f'input has {D} columns, the model has {model.n_dof} DoFs')
    if T < 2:
        raise ValueError(f'input has {T} samples, need at least 2')
    obs = model.observed_idx if observed_idx is None else np.asarray(observed_idx)
    ctl = model.controlled_idx
    filt = make_filter(model, kind, config)
    dt = 1.0 / rate_hz
    every = 1 if predict_rate_hz is None else max(int(round(rate_hz / predict_rate_hz)), 1)
    counts = dict(zip(CHECKPOINTS, checkpoint_counts(T, CHECKPOINTS)))
    by_count = {n: c for c, n in counts.items()}
    out: dict = {}
    times_ms = []
    phases, vels, stds = np.empty(T), np.empty(T), np.empty(T)
    y_obs = data[:, obs]
    acc = 0.0                      # seconds spent since the previous prediction call
    for k in range(T):
        t0 = time.perf_counter()
        filt.assimilate(y_obs[k], 0.0 if k == 0 else dt)
        acc += time.perf_counter() - t0
        phases[k], vels[k], stds[k] = filt.phase, filt.phase_velocity, filt.phase_std
        remaining = T - (k + 1)
        if (k + 1) % every == 0 and remaining > 0:
            t0 = time.perf_counter()
            filt.rollout(n_samples=remaining)
            times_ms.append((acc + time.perf_counter() - t0) * 1e3)
            acc = 0.0
        c = by_count.get(k + 1)
        if c is not None:                       # scoring, outside the timed calls
            key = f'rmse_{int(round(c * 100))}'
            if remaining > 0:
                pred = filt.rollout(n_samples=remaining).controlled
                out[key] = rmse(pred, data[k + 1:, ctl])
            else:
                pred, _ = filt.state_at_phase()
                out[key] = rmse(pred, data[-1, ctl])
    out['phase_error_end'] = phase_error(filt.phase, 1.0)
    out['phase_end'] = filt.phase
    out['n_samples'] = T
    times = np.array(times_ms) if times_ms else np.zeros(1)
    out['update_ms_mean'] = float(times.mean())
    out['update_ms_p99'] = float(np.percentile(times, 99))
    return out, Trace(phases, vels, stds)


def aggregate(results: list[dict]) -> dict:
    """Mean of every numeric metric over inputs."""
    keys = [k for k in results[0] if isinstance(results[0][k], (int, float))] if results else []
    return {k: float(np.mean([r[k] for r in results if k in r])) for k in keys}


# ---------------------------------------------------------------------- known-phase oracle
class KnownPhaseOracle:
    """The model's prior conditioned on the observed DoFs at the *true* phases.

    With the phase of every sample known, the observation model is linear in the weights,
    ``z_t = H(phi_t) w_o + e_t``, so the posterior is exact Gaussian conditioning: the
    observed weights in information form, ``Lambda = Sigma_oo^-1 + sum H' R^-1 H``, and the
    controlled weights by their prior regression on them,
    ``E[w_c | y] = mu_c + Sigma_co Sigma_oo^-1 (E[w_o | y] - mu_o)``. No filter that must
    also infer the phase can do better on average: it is the floor of the temporal sweep.
    """

    def __init__(self, model: BipModel, measurement_noise_scale: float = 1.0) -> None:
        if not (np.isfinite(measurement_noise_scale) and measurement_noise_scale > 0):
            raise ValueError('measurement_noise_scale must be > 0')
        m = self.model = model
        self._obs, self._ctl = m.observed_idx, m.controlled_idx
        ow, cw = m.weight_index(self._obs), m.weight_index(self._ctl)
        self._mu_o, self._mu_c = m.mean_w[ow].copy(), m.mean_w[cw].copy()
        S_oo = m.cov_w[np.ix_(ow, ow)]
        self._P0 = np.linalg.inv(S_oo)
        self._P0 = 0.5 * (self._P0 + self._P0.T)
        self._G = np.linalg.solve(S_oo, m.cov_w[np.ix_(ow, cw)]).T   # Sigma_co Sigma_oo^-1
        self._r_inv = 1.0 / (m.noise_var[self._obs] * measurement_noise_scale)
        slices = m.weight_slices()
        starts = np.cumsum([0] + [slices[d].stop - slices[d].start for d in self._obs])
        self._o_cols = [np.arange(starts[j], starts[j + 1]) for j in range(self._obs.size)]
        self.reset()

    def reset(self) -> None:
        """Forget every observation (back to the prior)."""
        self._Lam = self._P0.copy()
        self._eta = self._P0 @ self._mu_o
        self.n_observations = 0

    def observe(self, y_obs: np.ndarray, phase: float) -> None:
        """Condition on one observation ``y_obs`` (data units) made at true ``phase``."""
        m = self.model
        z = m.to_scaled(np.asarray(y_obs, dtype=float).reshape(-1), self._obs)
        for j, d in enumerate(self._obs):
            row = m.bases[d].values(float(phase))[0]
            cols = self._o_cols[j]
            self._Lam[np.ix_(cols, cols)] += self._r_inv[j] * np.outer(row, row)
            self._eta[cols] += self._r_inv[j] * z[j] * row
        self.n_observations += 1

    def weights(self) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean of the (observed, controlled) weights, scaled units."""
        w_o = np.linalg.solve(self._Lam, self._eta)
        return w_o, self._mu_c + self._G @ (w_o - self._mu_o)

    def predict(self, phases: np.ndarray) -> np.ndarray:
        """Posterior-mean controlled DoFs ``(len(phases), D_c)`` at ``phases``, data units."""
        m = self.model
        phases = np.atleast_1d(np.asarray(phases, dtype=float))
        _, w_c = self.weights()
        out = np.empty((phases.size, self._ctl.size))
        start = 0
        for j, d in enumerate(self._ctl):
            nb = m.bases[d].n_basis
            out[:, j] = m.bases[d].values(phases) @ w_c[start:start + nb]
            start += nb
        return m.from_scaled(out, self._ctl)


def true_phase_linear(T: int) -> np.ndarray:
    """The replay convention's true phase: ``0 .. 1`` evenly over the ``T`` samples."""
    return np.linspace(0.0, 1.0, T)


def oracle_sequence(model: BipModel, data: np.ndarray, true_phase: np.ndarray | None = None,
                    measurement_noise_scale: float = 1.0,
                    observed_idx: np.ndarray | None = None) -> dict:
    """Score the known-phase oracle on ``data (T, D)`` with evaluate's checkpoints.

    At each checkpoint (``ceil(c T)`` samples seen) the oracle predicts the controlled DoFs
    at the true phases of the remaining samples (at 100 %: of the last one).
    ``true_phase`` defaults to :func:`true_phase_linear`.
    """
    data = np.asarray(data, dtype=float)
    T = data.shape[0]
    phase = true_phase_linear(T) if true_phase is None else np.asarray(true_phase, float)
    if phase.shape != (T,):
        raise ValueError(f'true_phase has shape {phase.shape}, expected ({T},)')
    obs = model.observed_idx if observed_idx is None else np.asarray(observed_idx)
    ctl = model.controlled_idx
    oracle = KnownPhaseOracle(model, measurement_noise_scale)
    counts = dict(zip(checkpoint_counts(T, CHECKPOINTS), CHECKPOINTS))
    out: dict = {}
    for k in range(T):
        oracle.observe(data[k, obs], phase[k])
        c = counts.get(k + 1)
        if c is None:
            continue
        key = f'rmse_{int(round(c * 100))}'
        if k + 1 < T:
            out[key] = rmse(oracle.predict(phase[k + 1:]), data[k + 1:, ctl])
        else:
            out[key] = rmse(oracle.predict(phase[-1:])[0], data[-1, ctl])
    return out
