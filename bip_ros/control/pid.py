"""Vectorised per-muscle PID on pressure, run by the PAM driver at 500 Hz.

``command = kff*reference + kp*e + I - kd*d(measured)/dt`` clamped to ``[out_min, out_max]``, where
``e = reference - measured``. The derivative acts on the measurement (no kick on setpoint
steps); the integral uses conditional integration (it is frozen for a channel whose output
is saturated in the direction the error would push it) and is bounded by ``±i_limit``.
The optional reference feedforward ``kff`` (1.0 for a valve whose command is a pressure)
makes the integral carry only the plant's offset (hysteresis, leaks).
The output is a valve command: the supply pressure the valve should try to reach (Pa).
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from bip_ros.control.limits import valve_bounds
from bip_ros.params import ConfigError, load_node

__all__ = ['PidGains', 'PidController']


@dataclass(frozen=True)
class PidGains:
    """Gains and limits; scalars or per-muscle sequences (broadcast against the muscle count).

    No defaults here: the values are the ``pam_driver`` parameters
    (``bip_ros.params.nodes.pam_driver``), read with :meth:`load` or given to
    :meth:`from_params`.
    """

    kp: float | tuple
    ki: float | tuple
    kd: float | tuple
    out_min: float | tuple
    out_max: float | tuple
    i_limit: float | tuple
    kff: float | tuple
    rate_hz: float

    @classmethod
    def from_params(cls, params: dict[str, Any], **overrides) -> 'PidGains':
        """The gains among ``params`` (pam_driver parameter names; others are ignored)."""
        kw = {f.name: params[f.name] for f in fields(cls) if f.name in params}
        kw.update(overrides)
        missing = [f.name for f in fields(cls) if f.name not in kw]
        if missing:
            raise ConfigError(f'PID gains: missing {", ".join(missing)}')
        kw = {k: tuple(v) if isinstance(v, list) else v for k, v in kw.items()}
        for key, val in kw.items():
            arr = np.asarray(val, dtype=float) if not isinstance(val, str) else np.array(np.nan)
            if not np.all(np.isfinite(arr)):
                raise ConfigError(f'PID gains: field {key!r} must be finite numbers')
        return cls(**kw)

    @classmethod
    def load(cls, path: str | Path | None = None, **overrides) -> 'PidGains':
        """The shipped ``pam_driver`` gains (or those of the params file ``path``)."""
        return cls.from_params(load_node('pam_driver', path), **overrides)


class PidController:
    """``n`` independent PID loops stepped together with the measured time step."""

    def __init__(self, kp, ki, kd, out_min, out_max, i_limit, kff=0.0,
                 n: int | None = None) -> None:
        arrs = [np.asarray(v, dtype=float)
                for v in (kp, ki, kd, out_min, out_max, i_limit, kff)]
        if n is None:
            n = max((a.size for a in arrs if a.ndim), default=1)
        try:
            arrs = [np.broadcast_to(a, (n,)).astype(float) for a in arrs]
        except ValueError:
            raise ValueError(f'PID gains must be scalars or have {n} entries') from None
        self.kp, self.ki, self.kd, self.out_min, self.out_max, self.i_limit, self.kff = arrs
        if np.any(self.out_max < self.out_min):
            raise ValueError('PID out_max must be >= out_min')
        if np.any(self.i_limit < 0):
            raise ValueError('PID i_limit must be >= 0')
        self.n = n
        self.reset()

    @classmethod
    def from_gains(cls, gains: PidGains, n: int) -> 'PidController':
        return cls(gains.kp, gains.ki, gains.kd, gains.out_min, gains.out_max, gains.i_limit,
                   kff=gains.kff, n=n)

    @classmethod
    def for_muscles(cls, gains: PidGains, max_pa) -> 'PidController':
        """The PAM driver's PID (the one home of the rule, used by pam_driver and the
        in-process simulator): one loop per entry of ``max_pa``, its output bounded by
        :func:`bip_ros.control.limits.valve_bounds` (no valve command above a muscle's limit,
        no integral windup against it). ``valve_lo`` / ``valve_hi`` are those bounds, for
        ``clamp_valve`` on the command actually sent."""
        lo, hi = valve_bounds(gains.out_min, gains.out_max, max_pa)
        pid = cls(gains.kp, gains.ki, gains.kd, gains.out_min, hi, gains.i_limit,
                  kff=gains.kff, n=hi.size)
        pid.valve_lo, pid.valve_hi = lo, hi
        return pid

    def reset(self, command: np.ndarray | float | None = None) -> None:
        """Clear the integral and derivative memory; optionally preset the held command.

        With ``command`` given it becomes the held command (returned while ``dt`` is
        invalid); the integral starts at zero.
        """
        self._prev_meas: np.ndarray | None = None
        if command is None:
            self.integral = np.zeros(self.n)
            self.last_command = np.clip(np.zeros(self.n), self.out_min, self.out_max)
        else:
            c = np.broadcast_to(np.asarray(command, dtype=float), (self.n,))
            self.integral = np.zeros(self.n)
            self.last_command = np.clip(c, self.out_min, self.out_max).astype(float)

    def reset_channels(self, mask, command) -> None:
        """Clear the integral of the channels in ``mask`` and hold ``command`` there (a
        re-seed after a stall); the other channels keep their memory."""
        sel = np.asarray(mask, dtype=bool)
        c = np.clip(np.broadcast_to(np.asarray(command, dtype=float), (self.n,)),
                    self.out_min, self.out_max)
        self.integral = np.where(sel, 0.0, self.integral)
        self.last_command = np.where(sel, c, self.last_command)

    def step(self, reference: np.ndarray, measured: np.ndarray, dt: float) -> np.ndarray:
        """One control step; returns the clamped command (n,), a fresh array.

        A non-finite or non-positive ``dt`` (clock jump, duplicate stamp) holds the last
        command and leaves the controller's memory unchanged. Non-finite references or
        measurements hold that channel's last command.
        """
        if not (np.isfinite(dt) and dt > 0):
            return self.last_command.copy()
        ref = np.asarray(reference, dtype=float)
        meas = np.asarray(measured, dtype=float)
        ok = np.isfinite(ref) & np.isfinite(meas)
        err = np.where(ok, ref - meas, 0.0)
        if self._prev_meas is None:
            d_meas = np.zeros(self.n)
        else:
            d_meas = np.where(ok & np.isfinite(self._prev_meas), meas - self._prev_meas, 0.0) / dt
        p_term = self.kp * err
        d_term = -self.kd * d_meas
        trial = np.clip(self.integral + self.ki * err * dt, -self.i_limit, self.i_limit)
        ff = self.kff * np.where(ok, ref, 0.0)
        unclamped = ff + p_term + trial + d_term
        # conditional integration: do not integrate further into a saturated output
        winding = ((unclamped > self.out_max) & (err > 0)) | ((unclamped < self.out_min) & (err < 0))
        self.integral = np.where(winding | ~ok, self.integral, trial)
        out = np.clip(ff + p_term + self.integral + d_term, self.out_min, self.out_max)
        out = np.where(ok, out, self.last_command)
        self._prev_meas = np.where(np.isfinite(meas), meas, self._prev_meas
                                   if self._prev_meas is not None else np.nan)
        self.last_command = out
        return out.copy()
