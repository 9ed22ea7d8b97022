"""The BIP closed loop as a robot policy for ``protocol.run_interactions`` (ROS-free).

``BipPolicy`` does in one object what the node graph does in three nodes:

1. **filter** (bip node): every new 30 Hz hand sample is assimilated into a ``BipFilter``
   (a tracking dropout, a NaN row, only advances the filter in time);
2. **trajectory** (bip node): every ``round(hand_rate_hz / replan_hz)``-th sample
   (bip_node's ``publish_rate_hz``, 10 Hz by default, up to every observation) the filter
   rolls out the controlled DoFs from the current phase to 1 on a ``trajectory_step_s`` time
   grid, stamped with that sample's time (``time_from_start`` = rollout ``times``);
3. **smoother** (smoother node): at every policy call (10 Hz in ``run_interactions``) the
   latest trajectory is sampled at ``t - stamp`` (linear interpolation, ends held), passed
   through an ``AlphaBetaSmoother`` (reset to the rest pressures) and clamped to the muscle
   limits. ``run_interactions`` holds that reference for the 500 Hz PID + plant.

When an interaction starts and ends is decided by the same rules as in ``bip_node``
(:mod:`bip_ros.core.interaction`, ``BipPolicyConfig.interaction``): only while one runs are
samples assimilated and trajectories planned; before the start and after the end the
reference glides back to rest (the smoother node's behaviour on ``/bip/active`` False). The
report runs :data:`REPORT_INTERACTION` with ``start_at`` 0: started at the go signal (t = 0),
like ``bip-ros report --graph`` calling ``/bip_node/start``, and not ended by the rules inside
the window (only a partner lost for 2 s ends it), so its filter runs over the whole window.

Everything the report plots is kept in ``history``: one ``TraceSample`` row per assimilated
sample (phase, phase velocity and their stds), one ``InferenceStep`` per re-plan with its
predicted trajectory, and the interaction's start/end ``events``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bip_ros.params import MuscleSet, node_spec
from bip_ros.core.feasible import ReachableSet
from bip_ros.core.filter import BipFilter
from bip_ros.core.filter_config import FilterConfig
from bip_ros.core.filters import start_intervals, update_interval
from bip_ros.core.leadlag import LagModel, sample_led, sample_trajectory
from bip_ros.core.interaction import Event, Interaction, InteractionConfig
from bip_ros.core.model import BipModel
from bip_ros.core.smoother import AlphaBetaSmoother
from bip_ros.core.shaping import TrajectoryShaper
from bip_ros.sim.lag_id import resolve_lag

__all__ = ['DEFAULT_PHASE_ACCEL_NOISE', 'DEFAULT_REPLAN_HZ', 'DEFAULT_ALPHA',
           'DEFAULT_BETA', 'DEFAULT_ANCHOR_TOLERANCE_PA', 'REPORT_INTERACTION',
           'BipPolicyConfig', 'InferenceStep', 'PolicyHistory', 'BipPolicy']


DEFAULT_PHASE_ACCEL_NOISE: float = node_spec('bip_node')['phase_accel_noise'].default
"""Phase-acceleration noise of the closed loop's filter: bip_node's ``phase_accel_noise``
(``bip_ros.params.nodes.bip_node``), so the report and the graph run the same filter. Its
default is negative: the model's value (chosen by cross-validation at training)."""


DEFAULT_REPLAN_HZ: float = node_spec('bip_node')['publish_rate_hz'].default
"""Trajectory re-plans per second: bip_node's ``publish_rate_hz`` (10 Hz; the paper's 3 Hz
leaves 0.3 s old predictions between re-plans, bench/lag.py)."""


DEFAULT_ALPHA: float = node_spec('smoother')['alpha'].default
DEFAULT_BETA: float = node_spec('smoother')['beta'].default
"""The smoother node's alpha-beta gains (the paper's 0.5 / 0.1 before issue 13's feasible
trajectories removed the jumps they smooth)."""


DEFAULT_COMPENSATE_LAG: bool = node_spec('smoother')['compensate_lag'].default
DEFAULT_FEASIBLE: bool = node_spec('bip_node')['feasible_trajectory'].default
DEFAULT_ANCHOR_TOLERANCE_PA: float = node_spec('bip_node')['reference_anchor_tolerance_pa'].default
"""Lag compensation, the feasibility projection and its reference-anchor check: the graph's
defaults (smoother / bip_node parameters), so the report and the graph run the same chain."""


REPORT_INTERACTION = InteractionConfig(
    start_threshold_m=1.0,       # never starts by itself (the reach is < 0.7 m): started at the go
    pre_start_s=0.0,             # the filter starts at the go signal
    max_jump_m=0.15,
    tracking_timeout_s=2.0,      # a partner lost for 2 s ends it (a stalled timer is not a loss)
    end_phase=1.0, end_still_s=30.0,          # never completes inside the 10 s window
    still_radius_m=0.02,
    max_duration_s=0.0, stall_timeout_s=0.0,  # the window is the duration
    stall_min_progress=0.01)
"""The interaction rules of ``bip-ros report`` (core path and ``--graph``): the runner starts
each interaction at its go signal and the window ends it."""


def _default_filter_config() -> FilterConfig:
    # A rollout on a time grid is capped (when the phase velocity is ~0 the trajectory would
    # otherwise be max_rollout_samples long); 300 x 0.1 s = 30 s is ample for 10 s tasks.
    return FilterConfig(phase_accel_noise=DEFAULT_PHASE_ACCEL_NOISE, max_rollout_samples=300)


@dataclass
class BipPolicyConfig:
    """Rates and smoothing of the closed loop."""

    replan_hz: float = DEFAULT_REPLAN_HZ  # trajectory re-plans per second (<= hand rate)
    hand_rate_hz: float = 30.0        # rate of the hand samples (sets the re-plan stride)
    trajectory_step_s: float = 0.1    # time step of a predicted trajectory
    lookahead_s: float = 0.0          # start each trajectory this far ahead of the filter
    alpha: float = DEFAULT_ALPHA      # alpha-beta smoother gains (the smoother node's)
    beta: float = DEFAULT_BETA
    record_trajectories: bool = True  # keep every predicted trajectory in the history
    filter: FilterConfig = field(default_factory=_default_filter_config)
    interaction: InteractionConfig = REPORT_INTERACTION   # start/end rules (bip_node's)
    start_at: float | None = 0.0      # request a start at this time (the go signal); None: the
    #                                   interaction starts only when the hand moves
    compensate_lag: bool = DEFAULT_COMPENSATE_LAG  # sample the trajectory ahead by the
    #                                   identified lag (core.leadlag; the smoother's default)
    feasible: bool = DEFAULT_FEASIBLE  # project each trajectory onto the reachable set from
    #                                   the previous one at its stamp (core.feasible; bip_node's)
    lag: LagModel | None = None       # the lag to lead by; None: the model's (or the plant's)
    anchor_tolerance_pa: float = DEFAULT_ANCHOR_TOLERANCE_PA  # re-anchor a trajectory on the
    #                                   commanded reference when the robot is this far from
    #                                   the previous one (core.shaping; 0: off; bip_node's)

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
    events: list = field(default_factory=list)    # interaction starts/ends (interaction.Event)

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
        self.reach = ReachableSet.load(muscles)
        self.lag = self.config.lag if self.config.lag is not None else resolve_lag(model, muscles)
        self.shaper = TrajectoryShaper(self.reach, self._rest,
                                       lead_s=float(np.median(self.lag.lead_s)),
                                       tolerance_pa=self.config.anchor_tolerance_pa)
        self.filter = BipFilter(model, self.config.filter)
        self.smoother = AlphaBetaSmoother(self.config.alpha, self.config.beta)
        self.reset()

    def reset(self) -> None:
        """A new partner: filter back to the prior, smoother and robot at rest, interaction
        idle (started again at ``config.start_at``)."""
        self.filter.reset()
        self.smoother.reset(self._rest)
        self.shaper.reset()
        self.history = PolicyHistory()
        self.interaction = Interaction(self.config.interaction)
        self._start_pending = self.config.start_at
        self._n_seen = 0
        self._last_sample_t: float | None = None
        self._last_call_t: float | None = None
        self._traj: tuple[float, np.ndarray, np.ndarray] | None = None  # stamp, times, values

    # ------------------------------------------------------------------ the interaction
    def _request_due_start(self, t: float) -> None:
        if self._start_pending is not None and t >= self._start_pending:
            t_go, self._start_pending = self._start_pending, None
            self._apply(self.interaction.request_start(t_go))

    def _apply(self, ev: Event | None) -> None:
        """Act on an interaction event: a start resets the filter and assimilates the
        pre-start samples (dt as in bip_node); an end drops the trajectory (-> rest)."""
        if ev is None:
            return
        self.history.events.append(ev)
        if ev.ended:
            self._traj = None
            return
        self.filter.reset()
        self.shaper.reset()
        for stamp, y, dt in start_intervals(ev.samples, self.model.sample_rate_hz):
            self._record(stamp, np.asarray(y, float), dt)

    def _sample(self, t: float, y: np.ndarray) -> None:
        """One 30 Hz hand sample (a NaN row: a tracking dropout) through the interaction."""
        it = self.interaction
        self._request_due_start(t)
        valid = bool(np.all(np.isfinite(y)))
        if it.active:
            self._assimilate(t, y)
            if valid:
                self._apply(it.observe(t, y, self.filter.phase))
        else:
            self._last_sample_t = t
            if valid:
                self._apply(it.observe(t, y))
        self._apply(it.tick(t))

    # ------------------------------------------------------------------ the loop
    def _assimilate(self, t: float, y: np.ndarray) -> None:
        dt = None if self._last_sample_t is None else t - self._last_sample_t
        self._record(t, y, update_interval(dt))

    def _record(self, t: float, y: np.ndarray, dt: float) -> None:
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
        if cfg.feasible:
            r = r.replace(controlled=self.shaper(t, r.times, r.controlled)[0])
        self._traj = (t, r.times, r.controlled)
        keep = cfg.record_trajectories
        self.history.steps.append(InferenceStep(
            t, self._n_seen, f.phase, f.phase_velocity, f.phase_std, f.phase_velocity_std,
            r.times if keep else None, r.phases if keep else None,
            r.controlled.astype(np.float32) if keep else None))

    def _target(self, t: float, lead_s: np.ndarray | None = None) -> np.ndarray:
        """The latest trajectory at ``t`` (each muscle ``lead_s`` later; the rest pressures
        without one): what the smoother node samples."""
        if self._traj is None:
            return self._rest
        stamp, times, values = self._traj
        if lead_s is None:
            return sample_trajectory(times, values, t - stamp)
        return sample_led(times, values, t - stamp, lead_s)

    def __call__(self, t: float, hand_t: np.ndarray, hand: np.ndarray) -> np.ndarray:
        hand_t = np.asarray(hand_t, float)
        hand = np.asarray(hand, float).reshape(-1, 3)
        for k in range(self._n_seen, hand_t.shape[0]):
            self._sample(float(hand_t[k]), hand[k])
            self._n_seen += 1
            if self.interaction.active and (self._n_seen - 1) % self._every == 0:
                self._replan(float(hand_t[k]))        # samples 0, every, 2 every, ...
        self._request_due_start(t)
        dt = 0.0 if self._last_call_t is None else t - self._last_call_t
        self._last_call_t = t
        target = self._target(t, self.lag.lead_s if self.config.compensate_lag else None)
        self.history.ref_t.append(t)
        self.history.target.append(np.asarray(target, float).copy())
        if dt > 0:
            x = self.smoother.step(target, dt)
        else:
            x = self.smoother.x.copy()
        out = np.clip(x, self._lo, self._hi)
        self.smoother.x = np.clip(self.smoother.x, self._lo, self._hi)
        if self.shaper.tolerance_pa > 0:      # bip_node's /pam/reference subscription
            self.shaper.observe_reference(t, out)
        return out
