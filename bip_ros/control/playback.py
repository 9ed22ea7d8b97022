"""Playing one library trajectory as a rate-limited pressure reference (ROS-free).

:class:`Playback` is the ``trajectory_player`` node's state machine. Every ``step(dt)``
returns the next reference (n,) Pa, always through one :class:`PressureLimiter` (the
driver's rule: per-muscle [min, max] and ``|change| <= max_rate_pa_s * dt``), so the
reference is never faster than the rate limits, whatever the trajectory or the glide asks.

States: ``idle`` (rest) -> ``playing`` (the trajectory's clock runs from the play request)
-> ``gliding`` (after the last sample, or on cancel: from the current output linearly to rest
over ``glide_to_rest_s``, never faster than the rate limit) -> ``done`` or ``cancelled``
(at rest; a new play may start). ``fault`` is set from outside (:meth:`fault`): it glides
to rest as well and stays ``fault`` once there.
"""
from __future__ import annotations

import numpy as np

from bip_ros.control.limits import PressureLimiter
from bip_ros.io.trajectory_library import Trajectory
from bip_ros.params import MuscleSet

__all__ = ['STATES', 'Playback']

STATES = ('idle', 'playing', 'gliding', 'done', 'cancelled', 'fault')
#: the output is at rest when every muscle is this close (Pa)
REST_TOLERANCE_PA = 1.0


class Playback:
    """One trajectory at a time (module doc). ``max_rate_fraction`` scales the muscles'
    ``max_rate_pa_per_s`` (<= 1); ``max_dt_s`` caps one step's ``dt`` (a late tick never
    authorises a big jump)."""

    def __init__(self, muscles: MuscleSet, glide_to_rest_s: float = 2.0,
                 max_rate_fraction: float = 1.0, max_dt_s: float = 0.05) -> None:
        if not 0.0 < max_rate_fraction <= 1.0:
            raise ValueError(f'max_rate_fraction must lie in (0, 1], got {max_rate_fraction}')
        self.muscles = muscles
        self.rest = np.asarray(muscles.rest_pa, float)
        self.glide_to_rest_s = float(glide_to_rest_s)
        self.limiter = PressureLimiter(muscles.min_pa, muscles.max_pa,
                                       muscles.max_rate_pa_s * max_rate_fraction, self.rest,
                                       max_dt_s=max_dt_s)
        self.state = 'idle'
        self.trajectory: Trajectory | None = None
        self.elapsed_s = 0.0            # since the play request
        self.progress = 0.0             # trajectory time / duration, 0..1
        self.reason = ''                # why the last glide started (end, cancel, the fault)
        self._t = 0.0                   # trajectory clock
        self._glide_t = 0.0
        self._glide_from = self.rest.copy()
        self._after_glide = 'done'

    @property
    def output(self) -> np.ndarray:
        """The last reference (a copy), Pa."""
        return self.limiter.output

    @property
    def busy(self) -> bool:
        """A trajectory is playing or the reference is gliding to rest."""
        return self.state in ('playing', 'gliding')

    @property
    def trajectory_id(self) -> str:
        return self.trajectory.id if self.trajectory is not None else ''

    def play(self, trajectory: Trajectory) -> None:
        """Start ``trajectory`` from its time 0 (``RuntimeError`` while busy)."""
        if self.busy:
            raise RuntimeError(f'busy ({self.state} {self.trajectory_id})')
        self.trajectory = trajectory
        self.state, self.reason = 'playing', ''
        self._t = self.elapsed_s = self.progress = 0.0

    def cancel(self, reason: str = 'cancelled') -> bool:
        """Glide to rest from where the reference is; False when there is nothing to cancel."""
        if not self.busy:
            return False
        self._start_glide('cancelled', reason)
        return True

    def fault(self, reason: str) -> None:
        """Glide to rest and end in ``fault`` (``reason`` kept)."""
        self._start_glide('fault', reason)

    def _start_glide(self, after: str, reason: str) -> None:
        self.state, self._after_glide, self.reason = 'gliding', after, reason
        self._glide_t = 0.0
        self._glide_from = self.limiter.output

    def _glide_target(self) -> np.ndarray:
        if self.glide_to_rest_s <= 0:
            return self.rest.copy()
        s = min(self._glide_t / self.glide_to_rest_s, 1.0)
        return self._glide_from + s * (self.rest - self._glide_from)

    def step(self, dt: float) -> np.ndarray:
        """Advance ``dt`` s; the next reference (n,) Pa (rest while idle or finished)."""
        dt_ok = float(dt) if np.isfinite(dt) and dt > 0 else 0.0
        if self.state == 'playing':
            self._t += dt_ok
            self.elapsed_s += dt_ok
            traj = self.trajectory
            self.progress = min(self._t / traj.duration_s, 1.0) if traj.duration_s > 0 else 1.0
            target = traj.at(self._t)
            out = self.limiter.apply(target, dt)
            if self._t >= traj.duration_s:
                self._start_glide('done', 'end of trajectory')
            return out
        if self.state == 'gliding':
            self.elapsed_s += dt_ok
            self._glide_t += dt_ok
            out = self.limiter.apply(self._glide_target(), dt)
            if np.all(np.abs(out - self.rest) <= REST_TOLERANCE_PA):
                self.state = self._after_glide
            return out
        return self.limiter.apply(self.rest, dt)
