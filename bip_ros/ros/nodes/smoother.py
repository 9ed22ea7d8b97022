"""smoother: /bip/trajectory -> smooth, rate-limited /pam/reference at 10 Hz.

Keeps the latest valid ``/bip/trajectory`` (muscle names, Pa, ``time_from_start`` relative to
``header.stamp``); every tick (``rate_hz``, an rclpy timer) it evaluates the trajectory at the
current time (linear interpolation by time, held at the first/last point outside; with
``compensate_lag`` each muscle ahead by its identified dead time + lag, see
:func:`load_lead`), runs
:class:`bip_ros.core.smoother.AlphaBetaSmoother`, then a :class:`PressureLimiter` (rate limit
``max_rate_fraction`` x the muscle's ``max_rate_pa_per_s`` and the muscle's [min, max]) and
publishes ``/pam/reference``.

It glides back to the rest pressures (same smoother and rate limit, target = rest) while
``/bip/active`` is False or unknown, ``/human/tracking`` is False (or unknown when
``require_tracking``), or the trajectory is stale (no new one for ``trajectory_timeout_s``).
It starts at rest. Rejected trajectories (wrong/missing/duplicate names, point lengths,
NaN/inf, times not increasing, bad stamps, far out of range, floods) are dropped and counted.

With ``tick_on_trajectory`` (the default) the tick is phase-locked to the re-plans: a new
trajectory is turned into a reference at once (at most one such tick per 0.8 periods and
none within 0.2 periods of the last tick: then at the first poll after it), and while
trajectories stream the regular tick waits 1.25 periods for the next one. bip_node re-plans
at the smoother's rate with an arbitrary phase, so without it each re-plan reached the
reference 0-100 ms late (50 ms on average) and the graph's lag and RMSE depended on that
phase (issue 13, ``bench/lag_graph.py``). The clock is a poll timer at ``POLLS_PER_TICK`` x
``rate_hz``; the reference rate stays about ``rate_hz``, at most twice it.
"""
from __future__ import annotations

import math
import time

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from trajectory_msgs.msg import JointTrajectory

from bip_ros.control.limits import PressureLimiter
from bip_ros.control.validation import StampChecker, ValidationError, check_names
from bip_ros.core.leadlag import sample_led
from bip_ros.core.smoother import AlphaBetaSmoother
from bip_ros.params.nodes.smoother import SPEC
from bip_ros.ros.commander import SingleCommander
from bip_ros.ros.convert import (joint_state, now_sec, sec_to_stamp, stamp_to_sec,
                                 trajectory_arrays)
from bip_ros.ros.declare import declare_params, muscle_set
from bip_ros.ros.diagnostics import Diagnostics, RateMeter
from bip_ros.ros.inputs import DropLog, InputSet, bool_data
from bip_ros.ros.qos import COMMAND_QOS, RELIABLE_QOS, STATE_SUB_QOS
from bip_ros.ros.runtime import run


POLLS_PER_TICK = 5          # poll timer of tick_on_trajectory, per reference period
EARLY_GAP = 0.2             # x period: no tick closer than this to the last one
ARRIVAL_GAP = 0.8           # x period: at most one trajectory tick per this
STREAM_WAIT = 1.25          # x period: the regular tick while trajectories stream


def evaluate(times: np.ndarray, positions: np.ndarray, t: float) -> np.ndarray:
    """Positions (D,) at ``t`` by linear interpolation, held at the ends."""
    if t <= times[0]:
        return positions[0].copy()
    if t >= times[-1]:
        return positions[-1].copy()
    k = int(np.searchsorted(times, t, side='right'))
    w = (t - times[k - 1]) / (times[k] - times[k - 1])
    return (1.0 - w) * positions[k - 1] + w * positions[k]


def load_lead(model_path: str, muscles) -> np.ndarray:
    """Per-muscle lead (s) of the lag compensation: the ``control_lag`` of ``model_path`` (the
    default model when empty) or, without one, the plant model's (``sim.lag_id``)."""
    from bip_ros import paths
    from bip_ros.core.model import BipModel, ModelError
    from bip_ros.sim.lag_id import resolve_lag
    try:
        model = BipModel.load(model_path or paths.default_model_path())
    except (ModelError, OSError):
        model = None
    lag = resolve_lag(model, muscles)
    if lag.n != muscles.n:
        raise ValueError(f'lag model has {lag.n} muscles, the muscle set {muscles.n}')
    return lag.lead_s


def _check_alpha_beta(alpha: float, beta: float) -> str | None:
    try:
        AlphaBetaSmoother(alpha, beta)
    except (ValueError, TypeError) as exc:
        return str(exc)
    return None


def _check_pair(values: dict) -> str | None:
    """alpha and beta are checked together (the pair must be stable)."""
    reason = _check_alpha_beta(values['alpha'], values['beta'])
    return f"parameters 'alpha'/'beta': {reason}" if reason else None


class Smoother(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('smoother', **kwargs)
        self.p = p = declare_params(self, SPEC, self._apply_params, check=_check_pair)
        self.muscles = m = muscle_set(p)
        self.rate_hz, self.alpha, self.beta = p['rate_hz'], p['alpha'], p['beta']
        self.max_rate_fraction = p['max_rate_fraction']
        self.trajectory_timeout_s = p['trajectory_timeout_s']
        self.require_tracking = p['require_tracking']
        max_future, max_age = p['max_future_s'], p['trajectory_max_age_s']
        self.range_tol = p['range_tolerance_pa']
        max_rate = p['trajectory_max_rate_hz']
        self.max_points = p['max_points']
        period = p['diagnostics_period_s']

        self.limiter = PressureLimiter(m.min_pa, m.max_pa, m.max_rate_pa_s * self.max_rate_fraction,
                                       m.rest_pa, max_dt_s=max(0.05, 3.0 / self.rate_hz))
        self.ab = AlphaBetaSmoother(self.alpha, self.beta)
        self.compensate_lag = p['compensate_lag']
        self.lead_s = load_lead(p['lag_model_path'], m)
        self.ab.reset(m.rest_pa)
        self.drops = DropLog(self)
        self.inputs = InputSet(self, self.drops)
        self._stamps = StampChecker(max_future, max_age)
        self._traj: tuple[float, np.ndarray, np.ndarray] | None = None  # stamp, times, pos
        self._traj_rx: float | None = None
        self.active: bool | None = None
        self.tracking: bool | None = None
        self.mode = 'rest: not active'
        self.published = 0
        self.last_reference = m.rest_pa.copy()
        self._last_tick: float | None = None
        self.tick_on_trajectory = bool(p['tick_on_trajectory'])
        self._pending = False               # a trajectory not yet turned into a reference
        self._last_arrival_tick = -math.inf
        self.rate = RateMeter(50)

        self.pub = self.create_publisher(JointState, 'pam/reference', RELIABLE_QOS)
        self.trajectory_input = self.inputs.subscribe(
            JointTrajectory, 'bip/trajectory', COMMAND_QOS, validate=self._check_trajectory,
            deliver=self._take_trajectory, max_rate_hz=max_rate, burst=5,
            flood_text='above trajectory_max_rate_hz')
        # exactly one publisher (bip_node) may command: a second one sends us to rest
        self.commander = SingleCommander(self, self.trajectory_input.subscription.topic_name)
        self.inputs.subscribe(Bool, 'bip/active', STATE_SUB_QOS, validate=bool_data,
                              deliver=self._take_active)
        self.inputs.subscribe(Bool, 'human/tracking', STATE_SUB_QOS, validate=bool_data,
                              deliver=self._take_tracking)
        if self.tick_on_trajectory:
            self.timer = self.create_timer(1.0 / (self.rate_hz * POLLS_PER_TICK), self._poll)
        else:
            self.timer = self.create_timer(1.0 / self.rate_hz, self._tick)
        self.diagnostics = Diagnostics(self, period)
        self.diagnostics.add('reference', self._diag)
        self.diagnostics.add_inputs(self.inputs)

    def _apply_params(self, changed: dict) -> None:
        """Dynamic parameters take effect at the next tick."""
        for name, value in changed.items():
            if name == 'alpha':
                self.alpha = self.ab.alpha = value
            elif name == 'beta':
                self.beta = self.ab.beta = value
            elif name == 'trajectory_timeout_s':
                self.trajectory_timeout_s = value
            elif name == 'require_tracking':
                self.require_tracking = value
            elif name == 'compensate_lag':
                self.compensate_lag = value

    # ------------------------------------------------------------------ inputs
    @property
    def trajectories_accepted(self) -> int:
        return self.trajectory_input.accepted

    def _take_active(self, active: bool) -> None:
        self.active = active
        if not self.active:
            self._traj = None           # an interaction ended: never reuse its trajectory

    def _take_tracking(self, tracking: bool) -> None:
        self.tracking = tracking

    def _take_trajectory(self, traj: tuple[float, np.ndarray, np.ndarray]) -> None:
        self._traj = traj
        self._traj_rx = time.monotonic()
        if self.tick_on_trajectory:
            self._pending = True
            self._poll()

    def _check_trajectory(self, msg: JointTrajectory) -> tuple[float, np.ndarray, np.ndarray]:
        fault = self.commander.check()
        if fault:
            self._traj = None
            raise ValidationError('commander', fault)
        m = self.muscles
        idx = check_names(msg.joint_names, m.names)
        n_pts = len(msg.points)
        if n_pts == 0:
            raise ValidationError('length', 'trajectory has no points')
        if n_pts > self.max_points:
            raise ValidationError('length', f'{n_pts} points > max_points {self.max_points}')
        try:
            times, pos = trajectory_arrays(msg)
        except ValueError as exc:
            raise ValidationError('length', str(exc)) from None
        if not np.all(np.isfinite(pos)):
            raise ValidationError('nonfinite', 'non-finite positions')
        if not np.all(np.isfinite(times)) or np.any(times < 0):
            raise ValidationError('time', 'time_from_start must be finite and >= 0')
        if n_pts > 1 and np.any(np.diff(times) <= 0):
            raise ValidationError('time', 'time_from_start not strictly increasing')
        pos = pos[:, idx]
        lo, hi = m.min_pa - self.range_tol, m.max_pa + self.range_tol
        bad = np.flatnonzero(np.any((pos < lo) | (pos > hi), axis=1))
        if bad.size:
            raise ValidationError('range', f'{bad.size} point(s) outside [min, max] +- '
                                  f'{self.range_tol:g} Pa, first at point {int(bad[0])}')
        stamp = self._stamps.check(stamp_to_sec(msg.header.stamp), now_sec(self))
        return stamp, times, pos

    # ------------------------------------------------------------------ the 10 Hz tick
    def _poll(self) -> None:
        """``tick_on_trajectory``'s clock: tick for a pending trajectory, or when the period
        (``STREAM_WAIT`` periods while trajectories stream) has passed."""
        now = time.monotonic()
        period = 1.0 / self.rate_hz
        if self._last_tick is None:
            self._tick()
            return
        gap = now - self._last_tick
        if self._pending and gap >= EARLY_GAP * period \
                and now - self._last_arrival_tick >= ARRIVAL_GAP * period:
            self._last_arrival_tick = now
            self._tick()
            return
        streaming = self._traj_rx is not None and now - self._traj_rx < 1.5 * period
        due = (STREAM_WAIT if streaming else 1.0) * period - 0.5 * period / POLLS_PER_TICK
        if gap >= due:
            self._tick()

    def _target(self, now_mono: float, now_ros: float) -> np.ndarray:
        rest = self.muscles.rest_pa
        if self.commander.check():
            self._traj = None           # never resume a trajectory from that time
            self.mode = f'rest: {self.commander.fault}'
            return rest
        if not self.active:
            self.mode = 'rest: not active'
            return rest
        if self.tracking is False or (self.tracking is None and self.require_tracking):
            self.mode = 'rest: tracking lost'
            return rest
        if self._traj is None or self._traj_rx is None:
            self.mode = 'rest: no trajectory'
            return rest
        if now_mono - self._traj_rx > self.trajectory_timeout_s:
            self.mode = 'rest: trajectory stale'
            return rest
        stamp, times, pos = self._traj
        self.mode = 'follow'
        if self.compensate_lag:
            return sample_led(times, pos, now_ros - stamp, self.lead_s)
        return evaluate(times, pos, now_ros - stamp)

    def _tick(self) -> None:
        now = time.monotonic()
        dt = (1.0 / self.rate_hz) if self._last_tick is None else now - self._last_tick
        self._last_tick = now
        self._pending = False
        now_ros = now_sec(self)         # the reference's stamp: read with the limiter's dt
        target = self._target(now, now_ros)
        x = self.ab.step(target, dt, 1.0 / self.rate_hz)
        if not np.all(np.isfinite(x)):      # never: defensive, restart from the output
            self.ab.reset(self.limiter.output)
            x = self.limiter.output
        out = self.limiter.apply(x, dt)
        if not np.allclose(out, x):
            # keep the smoother's state consistent with what was sent (no wind-up)
            self.ab.x = out.copy()
            self.ab.v = np.clip(self.ab.v, -self.limiter.max_rate_pa_s,
                                self.limiter.max_rate_pa_s)
        self.last_reference = out
        self.pub.publish(joint_state(self.muscles.names, out, sec_to_stamp(now_ros)))
        self.published += 1
        self.rate.tick(now)

    def _diag(self):
        age = math.inf if self._traj_rx is None else time.monotonic() - self._traj_rx
        c = self.limiter.counters
        vals = {'mode': self.mode, 'rate_hz': self.rate.rate(), 'published': self.published,
                'trajectory_age_s': age, 'active': self.active, 'tracking': self.tracking,
                'rate_hits': c.rate_hits, 'clamp_hits': c.clamp_hits}
        level = Diagnostics.OK if self.mode == 'follow' or self.mode.endswith('not active') \
            else Diagnostics.WARN
        if self.commander.fault:
            level = Diagnostics.ERROR
        vals.update({f'commander_{k}': v for k, v in self.commander.status().items()})
        return level, self.mode, vals


def main(args=None) -> int:
    return run(Smoother, args)


if __name__ == '__main__':
    raise SystemExit(main())
