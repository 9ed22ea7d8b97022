"""The BIP closed loop as a robot policy for ``protocol.run_interactions`` (ROS-free).

``BipPolicy`` does in one object what the node graph does in three nodes:

1. **filter** (bip node): every new 30 Hz hand sample is assimilated into a ``BipFilter``
   (a tracking dropout, a NaN row, only advances the filter in time);
2. **trajectory** (bip node): every ``round(hand_rate_hz / replan_hz)``-th sample (3 Hz by
   default, up to every observation) the filter rolls out the controlled DoFs from the
   current phase to 1 on a ``trajectory_step_s`` time grid, stamped with that sample's time
   (``time_from_start`` = rollout ``times``);
3. **smoother** (smoother node): at every policy call (10 Hz in ``run_interactions``) the
   latest trajectory is sampled at ``t - stamp`` (linear interpolation, ends held), passed
   through an ``AlphaBetaSmoother`` (reset to the rest pressures) and clamped to the muscle
   limits. ``run_interactions`` holds that reference for the 500 Hz PID + plant.

Everything the report plots is kept in ``history``: one ``TraceSample`` row per assimilated
sample (phase, phase velocity and their stds) and one ``InferenceStep`` per re-plan with its
predicted trajectory.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bip_ros.params import MuscleSet, node_spec
from bip_ros.core.filter import BipFilter, FilterConfig
from bip_ros.core.model import BipModel
from bip_ros.core.smoother import AlphaBetaSmoother

__all__ = ['DEFAULT_PHASE_ACCEL_NOISE', 'BipPolicyConfig', 'InferenceStep', 'PolicyHistory', 'BipPolicy']


DEFAULT_PHASE_ACCEL_NOISE: float = node_spec('bip_node')['phase_accel_noise'].default
"""Phase-acceleration noise of the closed loop's filter: bip_node's ``phase_accel_noise``
(``bip_ros.params.nodes.bip_node``), so the report and the graph run the same filter. Its
default is negative: the model's value (chosen by cross-validation at training)."""


def _default_filter_config() -> FilterConfig:
    # A rollout on a time grid is capped (when the phase velocity is ~0 the trajectory would
    # otherwise be max_rollout_samples long); 300 x 0.1 s = 30 s is ample for 10 s tasks.
    return FilterConfig(phase_accel_noise=DEFAULT_PHASE_ACCEL_NOISE, max_rollout_samples=300)


@dataclass
class BipPolicyConfig:
    """Rates and smoothing of the closed loop."""

    replan_hz: float = 3.0            # trajectory re-plans per second (<= hand rate)
    hand_rate_hz: float = 30.0        # rate of the hand samples (sets the re-plan stride)
    trajectory_step_s: float = 0.1    # time step of a predicted trajectory
    lookahead_s: float = 0.0          # start each trajectory this far ahead of the filter
    alpha: float = 0.5                # alpha-beta smoother gains
    beta: float = 0.1
    record_trajectories: bool = True  # keep every predicted trajectory in the history
    filter: FilterConfig = field(default_factory=_default_filter_config)

    @property
    def replan_every(self) -> int:
        if not (self.replan_hz > 0 and self.hand_rate_hz > 0):
            raise ValueError('replan_hz and hand_rate_hz must be > 0')
        return max(1, int(round(self.hand_rate_hz / self.replan_hz)))


@dataclass
class InferenceStep:
    """One re-plan: the filter state and the trajectory handed to the smoother."""

    t: float                     # stamp (s): time of the last assimilated sample
    n_samples: int               # hand samples assimilated so far
    phase: float
    phase_velocity: float        # 1/s
    phase_std: float
    phase_velocity_std: float
    times: np.ndarray | None     # (N,) s after ``t``
    phases: np.ndarray | None    # (N,)
    controlled: np.ndarray | None  # (N, n_muscles) Pa


@dataclass
class PolicyHistory:
    """Per-sample filter trace and per-inference-step record of one interaction."""

    t: list = field(default_factory=list)
    phase: list = field(default_factory=list)
    phase_velocity: list = field(default_factory=list)
    phase_std: list = field(default_factory=list)
    phase_velocity_std: list = field(default_factory=list)
    steps: list = field(default_factory=list)
    ref_t: list = field(default_factory=list)
    target: list = field(default_factory=list)    # trajectory sampled before smoothing

    def arrays(self) -> dict[str, np.ndarray]:
        """The per-sample trace as arrays."""
        return {k: np.asarray(getattr(self, k), float)
                for k in ('t', 'phase', 'phase_velocity', 'phase_std', 'phase_velocity_std')}

    def at(self, time_s: float) -> dict[str, float]:
        """Filter state after the last sample stamped at or before ``time_s``."""
        t = np.asarray(self.t)
        if t.size == 0:
            raise ValueError('no samples assimilated')
        k = max(int(np.searchsorted(t, time_s + 1e-9, side='right')) - 1, 0)
        return {'t': float(t[k]), 'phase': self.phase[k], 'phase_velocity': self.phase_velocity[k],
                'phase_std': self.phase_std[k], 'phase_velocity_std': self.phase_velocity_std[k]}


class BipPolicy:
    """``policy(t, hand_t, hand) -> (n_muscles,) Pa`` driven by a BIP model (see module doc)."""

    def __init__(self, model: BipModel, muscles: MuscleSet,
                 config: BipPolicyConfig | None = None) -> None:
        self.config = config or BipPolicyConfig()
        if len(model.controlled_idx) != muscles.n or len(model.observed_idx) != 3:
            raise ValueError(f'model controls {len(model.controlled_idx)} DoFs from '
                             f'{len(model.observed_idx)} observed; need {muscles.n} muscles '
                             f'from the 3 hand coordinates')
        if not (self.config.trajectory_step_s > 0):
            raise ValueError('trajectory_step_s must be > 0')
        self.model = model
        self.muscles = muscles
        self._lo = np.asarray(muscles.min_pa, float)
        self._hi = np.asarray(muscles.max_pa, float)
        self._rest = np.asarray(muscles.rest_pa, float)
        self._every = self.config.replan_every
        self.filter = BipFilter(model, self.config.filter)
        self.smoother = AlphaBetaSmoother(self.config.alpha, self.config.beta)
        self.reset()

    def reset(self) -> None:
        """A new interaction: filter back to the prior, smoother and robot at rest."""
        self.filter.reset()
        self.smoother.reset(self._rest)
        self.history = PolicyHistory()
        self._n_seen = 0
        self._last_sample_t: float | None = None
        self._last_call_t: float | None = None
        self._traj: tuple[float, np.ndarray, np.ndarray] | None = None  # stamp, times, values

    # ------------------------------------------------------------------ the loop
    def _assimilate(self, t: float, y: np.ndarray) -> None:
        dt = 0.0 if self._last_sample_t is None else max(t - self._last_sample_t, 0.0)
        if np.all(np.isfinite(y)):
            self.filter.assimilate(y, dt)
        else:
            self.filter.predict(dt)         # dropout: time passes, nothing observed
        self._last_sample_t = t
        f, h = self.filter, self.history
        h.t.append(t)
        h.phase.append(f.phase)
        h.phase_velocity.append(f.phase_velocity)
        h.phase_std.append(f.phase_std)
        h.phase_velocity_std.append(f.phase_velocity_std)

    def _replan(self, t: float) -> None:
        f, cfg = self.filter, self.config
        r = f.rollout(time_step=cfg.trajectory_step_s, lookahead_s=cfg.lookahead_s)
        self._traj = (t, r.times, r.controlled)
        keep = cfg.record_trajectories
        self.history.steps.append(InferenceStep(
            t, self._n_seen, f.phase, f.phase_velocity, f.phase_std, f.phase_velocity_std,
            r.times if keep else None, r.phases if keep else None,
            r.controlled.astype(np.float32) if keep else None))

    def _target(self, t: float) -> np.ndarray:
        if self._traj is None:
            return self._rest
        stamp, times, values = self._traj
        if times.shape[0] == 1:
            return values[0]
        tau = t - stamp
        k = int(np.searchsorted(times, tau, side='right'))
        if k <= 0:
            return values[0]
        if k >= times.shape[0]:
            return values[-1]
        w = (tau - times[k - 1]) / (times[k] - times[k - 1])
        return values[k - 1] + w * (values[k] - values[k - 1])

    def __call__(self, t: float, hand_t: np.ndarray, hand: np.ndarray) -> np.ndarray:
        hand_t = np.asarray(hand_t, float)
        hand = np.asarray(hand, float).reshape(-1, 3)
        for k in range(self._n_seen, hand_t.shape[0]):
            self._assimilate(float(hand_t[k]), hand[k])
            self._n_seen += 1
            if (self._n_seen - 1) % self._every == 0:   # samples 0, every, 2 every, ...
                self._replan(float(hand_t[k]))
        dt = 0.0 if self._last_call_t is None else t - self._last_call_t
        self._last_call_t = t
        target = self._target(t)
        self.history.ref_t.append(t)
        self.history.target.append(np.asarray(target, float).copy())
        if dt > 0:
            x = self.smoother.step(target, dt)
        else:
            x = self.smoother.x.copy()
        out = np.clip(x, self._lo, self._hi)
        self.smoother.x = np.clip(self.smoother.x, self._lo, self._hi)
        return out
