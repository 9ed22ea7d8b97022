"""The run-time knobs of the BIP EKF (:class:`FilterConfig`, not part of the model), their
validation and defaults, and the phase process noise both filters run
(:func:`resolve_phase_accel_noise`, :func:`process_noise`; :mod:`bip_ros.core.filter`,
:mod:`bip_ros.core.ebip`), and the predictive log-likelihood both report
(:func:`innovation_log_likelihood`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bip_ros.params import node_spec

from .model import BipModel

__all__ = ['FilterConfig', 'default_stillness_false_alarm', 'check_false_alarm',
           'check_shared_fields',
           'DEFAULT_PHASE_ACCEL_NOISE', 'resolve_phase_accel_noise', 'process_noise',
           'innovation_log_likelihood']


@dataclass
class FilterConfig:
    """Run-time knobs of the filter (not part of the model)."""

    # white-noise phase acceleration spectral density (1/s^3); None or negative: the model's
    # (``BipModel.phase_accel_noise``, or DEFAULT_PHASE_ACCEL_NOISE for an untuned model)
    phase_accel_noise: float | None = None
    measurement_noise_scale: float = 1.0  # multiplies the model's per-DoF noise variances
    initial_phase: float = 0.0
    max_rollout_samples: int = 2000       # cap of a rollout by time step when phase velocity ~ 0
    min_phase_velocity: float = 0.0       # the phase velocity is kept >= this (1/s)
    full_covariance: bool = False         # also maintain the full controlled covariance block
    pending_limit: int = 256              # low-rank columns stacked before they are folded in
    joseph: bool = False                  # Joseph-form update of the active block (slower)
    # per-observation probability that the still-hand test takes a still hand for a moving
    # one (bip_ros.core.stillness); 0: no onset hold and no end-rest floor
    stillness_false_alarm: float = field(default_factory=lambda: default_stillness_false_alarm())
    # hold the phase while the hand is stopped in the reach (pause.PauseWatch; a stop
    # where the posterior predicts the reach's end is an arrival, not a pause, and one the
    # prior's own observed hand makes while the interaction goes on is no pause either,
    # nor a still hand whose last move was already slower than the filter's pace)
    pause_hold: bool = True
    # relative phase-velocity process noise: the acceleration noise scales with
    # (v / prior mean velocity)^2, at least this fraction^2 of it (a tempo that wanders by a
    # share of itself); None: the paper's constant noise
    velocity_noise_floor: float | None = None
    # the phase velocity from the partner's own reach (tempo.OnsetTempo): the time from
    # the motion onset to the prior's mid-reach distance; needs the still-hand rules
    onset_tempo: bool = True

    def validate(self) -> None:
        check_shared_fields(self, 'filter config')
        f = self.velocity_noise_floor
        if f is not None and not (math.isfinite(f) and f > 0):
            raise ValueError(f'filter config velocity_noise_floor must be > 0 or None, got {f}')
        if int(self.pending_limit) < 1:
            raise ValueError('filter config pending_limit must be >= 1')


def check_shared_fields(cfg, label: str, non_negative: tuple[str, ...] = ()) -> None:
    """The checks of the fields both filter configs have (``FilterConfig`` and
    ``ebip.EnsembleConfig``); ``label`` names the config in the error, ``non_negative`` its
    own fields that must be finite and >= 0 as well."""
    q = cfg.phase_accel_noise
    if q is not None and not math.isfinite(q):
        raise ValueError(f'{label} phase_accel_noise must be finite, got {q}')
    check_false_alarm(cfg.stillness_false_alarm)
    for name in ('measurement_noise_scale', 'min_phase_velocity') + non_negative:
        v = getattr(cfg, name)
        if not (math.isfinite(v) and v >= 0):
            raise ValueError(f'{label} {name} must be a finite number >= 0, got {v}')
    if cfg.measurement_noise_scale <= 0:
        raise ValueError(f'{label} measurement_noise_scale must be > 0')
    if not 0.0 <= cfg.initial_phase <= 1.0:
        raise ValueError(f'{label} initial_phase must lie in [0, 1], got {cfg.initial_phase}')
    if int(cfg.max_rollout_samples) < 2:
        raise ValueError(f'{label} max_rollout_samples must be >= 2')


def default_stillness_false_alarm() -> float:
    """bip_node's ``stillness_false_alarm`` default (its one home is the node's spec)."""
    return float(node_spec('bip_node')['stillness_false_alarm'].default)


def check_false_alarm(a: float) -> None:
    if not (math.isfinite(a) and 0.0 <= a < 1.0):
        raise ValueError(f'filter config stillness_false_alarm must lie in [0, 1), got {a}')


DEFAULT_PHASE_ACCEL_NOISE = 1e-3
"""Phase process noise (1/s^3) of a model trained without tuning (format 1 or raw ``train``)."""


def resolve_phase_accel_noise(model: BipModel, override: float | None = None) -> float:
    """The phase process noise a filter runs: ``override`` when it is >= 0, else the model's."""
    if override is not None and override >= 0:
        return float(override)
    q = model.phase_accel_noise
    return DEFAULT_PHASE_ACCEL_NOISE if q is None else float(q)


def process_noise(dt: float, q: float) -> np.ndarray:
    """Discrete white-noise-acceleration covariance of (phase, phase velocity) over ``dt``."""
    return q * np.array([[dt ** 3 / 3.0, dt ** 2 / 2.0], [dt ** 2 / 2.0, dt]])


def innovation_log_likelihood(innovation: tuple[np.ndarray, np.ndarray] | None) -> float:
    """log N(z; h, S) of an update's observation from ``(r, L)``: its whitened innovation
    ``r = L^-1 (z - h)`` and the Cholesky factor ``L`` of ``S = L L'``; 0.0 for None (no
    update yet). The filters keep ``(r, L)`` and compute this only when asked."""
    if innovation is None:
        return 0.0
    r, L = innovation
    return -0.5 * float(r @ r) - float(np.log(np.diag(L)).sum()) - 0.5 * r.shape[0] * _LOG_2PI


_LOG_2PI = math.log(2.0 * math.pi)
