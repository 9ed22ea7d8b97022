"""Replay a recorded interaction through the filter and score it (docs/INTERFACES.md)."""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .filter import BipFilter, FilterConfig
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
                      config: FilterConfig | None = None,
                      observed_idx: np.ndarray | None = None) -> tuple[dict, Trace]:
    """Replay ``data (T, D)`` (model DoF order) one sample at a time; return metrics and a trace.

    A prediction (roll-out of all controlled DoFs over the remaining samples) is made after
    every sample, or ``predict_rate_hz`` times a second; its wall time, including the
    assimilation of the samples since the previous prediction, gives ``update_ms_*``.
    """
    data = np.asarray(data, dtype=float)
    T, D = data.shape
    if D != model.n_dof:
        raise ValueError(f'input has {D} columns, the model has {model.n_dof} DoFs')
    if T < 2:
        raise ValueError(f'input has {T} samples, need at least 2')
    obs = model.observed_idx if observed_idx is None else np.asarray(observed_idx)
    ctl = model.controlled_idx
    filt = BipFilter(model, config)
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
