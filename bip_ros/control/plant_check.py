"""Measured pressures against the driver's own plant model: spoofed, frozen or replayed sensors,
stuck valves and leaks are detected within a bounded time.

The model is the plant that :mod:`bip_ros.sim.plant` simulates (its parameters are
:class:`bip_ros.params.plant.PlantParams`, ``config/plant.yaml``): the valve command reaches
the muscle after a dead time, through a play of half-width ``hysteresis_pa``, a first-order lag
whose time constant is interpolated in pressure, choked-flow slew limits and the hard limits
``[0, supply]``. The driver's commands are known exactly; what is not known is *when* the plant
applies each of them (DDS latency of the command and of the measurement, which the ``max_age``
checks bound). So :class:`PlantCheck` runs the model twice per muscle as an **envelope**:

- ``lower`` is driven by the smallest command of the window ``[t - dead_time - latency, t -
  dead_time]`` minus the play, ``upper`` by the largest plus the play. The lag + slew limit is
  monotone in its input, so a plant that applied those commands with any delay in the window
  lies between ``lower`` and ``upper``. At rest the envelope is the play wide (4 kPa); during
  a move it widens by what the plant could have done in ``latency``.
- A new measurement more than ``margin_pa`` outside the envelope is a residual; ``samples``
  consecutive residuals of one muscle are a fault naming the muscle(s) (measured value and
  envelope). ``margin_pa`` is a multiple of the sensor noise (docs/SAFETY.md: 10 kPa = 12.5
  sigma); ``samples`` rides through single spikes.
- A sensor that repeats a value bit for bit ``frozen_samples`` times in a row while the model's
  sensor has noise is frozen (a real reading with Gaussian noise never repeats); 0 disables it.
- A gap in the driver's own ticks longer than ``gap_s`` (the driver stalled: the device watchdog
  may have vented) widens the envelope to include the safe pressure instead of tripping. A
  tick longer than ``step_cap_s`` lets each bound advance by anything from the cap to the
  tick (sim_plant and the internal plant advance at most 0.05 s per step: after a stall the
  plant is behind real time).

ROS-free; the driver feeds it from its 500 Hz tick (``bip_ros.ros.driver_plant``).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from bip_ros.params.plant import PlantParams

__all__ = ['PlantCheck']


class PlantCheck:
    """The envelope check of ``n`` muscles (see the module doc).

    Call :meth:`reset` with the first measurement, then :meth:`step` once per control tick with
    the valve command sent in that tick and the measurement (``new``: it arrived since the last
    tick; only new measurements count). :attr:`fault` is the latched fault line or None.
    """

    def __init__(self, model: PlantParams, n: int, period_s: float, safe_pa,
                 margin_pa: float = 10000.0, samples: int = 10, latency_s: float = 0.3,
                 frozen_samples: int = 25, gap_s: float = 0.1, names=None,
                 step_cap_s: float = 0.05) -> None:
        if not (period_s > 0 and margin_pa >= 0 and latency_s >= 0 and gap_s > 0):
            raise ValueError('plant check: period_s, gap_s > 0 and margin_pa, latency_s >= 0')
        if int(samples) < 1 or int(frozen_samples) < 0:
            raise ValueError('plant check: samples >= 1 and frozen_samples >= 0 required')
        self.model, self.n, self.period_s = model, int(n), float(period_s)
        self.margin_pa, self.samples = float(margin_pa), int(samples)
        self.frozen_samples = int(frozen_samples) if model.sensor_noise_std_pa > 0 else 0
        self.gap_s = float(gap_s)
        self.step_cap_s = float(step_cap_s)
        self.safe_pa = np.broadcast_to(np.asarray(safe_pa, dtype=float), (self.n,)).copy()
        self.names = list(names) if names is not None else [str(i) for i in range(self.n)]
        # the window in seconds (ticks are irregular: late ticks come in bursts); a plant
        # stepping by dt applies, over the step, a command up to dt (and its step order and
        # clock skew: two periods) younger than its dead time
        self._dead = model.dead_time_s
        self._d_max = model.dead_time_s + float(latency_s)
        size = int(2 * self._d_max / self.period_s) + 8   # one entry per half period at most
        self._tp = np.asarray(model.tau_pressure_pa, dtype=float)
        self._ts = np.asarray(model.tau_s, dtype=float)
        self._hist_lo = np.zeros((size, self.n))
        self._hist_hi = np.zeros((size, self.n))
        self._hist_t = np.full(size, -np.inf)
        self.initialised = False
        self.worst_excess_pa = 0.0      # largest distance outside the envelope seen (Pa)
        self.residual_samples = 0       # measurements outside envelope + margin (all muscles)
        self.fault: str | None = None
        self.faulted_muscles: list[int] = []
        self.suspect = False            # the last new measurement had a residual

    def reset(self, measured) -> None:
        """Settle the model at ``measured`` (n,) Pa: the envelope is the play around it."""
        p = np.clip(np.asarray(measured, dtype=float), 0.0, self.model.supply_pressure_pa)
        self._hist_lo[:] = p
        self._hist_hi[:] = p
        self._hist_t[:] = -np.inf      # settled: p since forever
        self._head = 0
        self._t = 0.0
        self.lower = p - self.model.hysteresis_pa
        self.upper = p + self.model.hysteresis_pa
        self._count = np.zeros(self.n, dtype=int)
        self._same = np.zeros(self.n, dtype=int)
        self._prev: np.ndarray | None = None
        self.fault = None
        self.faulted_muscles = []
        self.suspect = False
        self.initialised = True

    # ---- the model -----------------------------------------------------------------------
    def _lag(self, p: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        m = self.model
        tau = np.interp(p, self._tp, self._ts)
        dp = (u - p) * -np.expm1(-dt / tau)
        np.clip(dp, -m.max_exhaust_rate_pa_per_s * dt, m.max_fill_rate_pa_per_s * dt, out=dp)
        return np.clip(p + dp, 0.0, m.supply_pressure_pa)

    def _window(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Smallest / largest command the plant may be applying over the next ``dt``."""
        age = self._t - self._hist_t    # at the start of the step the plant just made
        d_min = max(0.0, self._dead - max(dt, 2 * self.period_s))
        sel = (age >= d_min) & (age <= self._d_max)
        older = np.flatnonzero(age > self._d_max)   # the entry in force at the window start
        if older.size:
            sel[older[np.argmin(age[older])]] = True
        if not sel.any():                           # all newer than d_min: the oldest one
            sel[np.argmax(age)] = True
        return self._hist_lo[sel].min(axis=0), self._hist_hi[sel].max(axis=0)

    def _push(self, cmd: np.ndarray) -> None:
        """Record this tick's command at model time ``_t``; ticks closer than half a period
        share one entry (its min and max), so the ring spans the window whatever the ticks."""
        h = self._head
        ok = np.isfinite(cmd)
        if self._t - self._hist_t[h] < 0.5 * self.period_s:
            self._hist_lo[h] = np.where(ok, np.minimum(self._hist_lo[h], cmd), self._hist_lo[h])
            self._hist_hi[h] = np.where(ok, np.maximum(self._hist_hi[h], cmd), self._hist_hi[h])
            return
        nxt = (h + 1) % self._hist_t.size
        self._hist_lo[nxt] = np.where(ok, cmd, self._hist_lo[h])
        self._hist_hi[nxt] = np.where(ok, cmd, self._hist_hi[h])
        self._hist_t[nxt] = self._t
        self._head = nxt

    def _widen_to_safe(self) -> None:
        """The driver stalled: the plant held its command or vented to ``safe_pa``."""
        self._hist_lo[:] = np.minimum(self._hist_lo.min(axis=0), self.safe_pa)
        self._hist_hi[:] = np.maximum(self._hist_hi.max(axis=0), self.safe_pa)
        self.lower = np.minimum(self.lower, self.safe_pa - self.model.hysteresis_pa)
        self.upper = np.maximum(self.upper, self.safe_pa + self.model.hysteresis_pa)

    # ---- one tick --------------------------------------------------------------------------
    def step(self, command, measured, dt: float, new: bool = True) -> str | None:
        """Advance the envelope by ``dt`` with this tick's ``command``; check ``measured``.
        Returns the fault line (latched until :meth:`reset`) or None."""
        if not self.initialised:
            self.reset(measured)
        cmd = np.clip(np.asarray(command, dtype=float), 0.0, self.model.supply_pressure_pa)
        if not np.isfinite(dt) or dt <= 0:
            dt = self.period_s
        if dt > self.gap_s:
            self._widen_to_safe()
        h = self.model.hysteresis_pa
        u_lo, u_hi = self._window(dt)   # the commands sent before this tick drove the plant
        lower, upper = self._lag(self.lower, u_lo - h, dt), self._lag(self.upper, u_hi + h, dt)
        if dt > self.step_cap_s:    # a plant caps its steps: it advanced by cap .. dt
            lower = np.minimum(lower, self._lag(self.lower, u_lo - h, self.step_cap_s))
            upper = np.maximum(upper, self._lag(self.upper, u_hi + h, self.step_cap_s))
        self.lower, self.upper = lower, upper
        self._t += dt
        self._push(cmd)                 # this tick's command, sent now
        if new and self.fault is None:
            self._check(np.asarray(measured, dtype=float))
        return self.fault

    def _check(self, meas: np.ndarray) -> None:
        excess = np.maximum(meas - self.upper, self.lower - meas)
        self.worst_excess_pa = max(self.worst_excess_pa, float(np.max(excess)))
        out = excess > self.margin_pa
        self.residual_samples += int(np.count_nonzero(out))
        self.suspect = bool(np.any(out))
        self._count = np.where(out, self._count + 1, 0)
        if self._prev is not None and self.frozen_samples:
            self._same = np.where(meas == self._prev, self._same + 1, 0)
        self._prev = meas.copy()
        bad = np.flatnonzero(self._count >= self.samples)
        frozen = np.flatnonzero(self._same >= self.frozen_samples) if self.frozen_samples \
            else np.array([], dtype=int)
        if bad.size:
            self._trip(bad, meas, f'measured pressure outside the plant model by more than '
                       f'{self.margin_pa:g} Pa for {self.samples} samples')
        elif frozen.size:
            self._trip(frozen, meas, f'sensor frozen (same value {self.frozen_samples} times)')

    def _trip(self, idx: np.ndarray, meas: np.ndarray, why: str) -> None:
        parts = [f'{self.names[i]} {meas[i] / 1e3:.1f} kPa (model {self.lower[i] / 1e3:.1f}'
                 f'..{self.upper[i] / 1e3:.1f})' for i in idx[:6]]
        more = f' and {idx.size - 6} more' if idx.size > 6 else ''
        self.faulted_muscles = idx.tolist()
        self.fault = (f'plant check: {why}: {len(idx)} muscle(s): ' + ', '.join(parts) + more
                      + ' (spoofed/frozen sensor, stuck valve or leak)')

    def status(self) -> dict[str, Any]:
        """Values for ``/diagnostics``."""
        return {'fault': self.fault or 'none', 'worst_excess_pa': round(self.worst_excess_pa, 1),
                'residual_samples': self.residual_samples, 'margin_pa': self.margin_pa,
                'samples': self.samples,
                'envelope_width_max_pa': round(float(np.max(self.upper - self.lower)), 1)
                if self.initialised else 0.0}
