"""Simulated proportional valves and McKibben muscles: valve commands in, measured pressures out.

Valve command semantics: ``valve_cmd[i]`` is the pressure (gauge Pa) the valve of muscle ``i``
tries to establish in the muscle, i.e. the desired supply-side pressure. The true muscle
pressure follows it through, in order:

1. a dead time (valve switching + tubing transport), a time-stamped ring buffer;
2. hysteresis, a play (backlash) operator of half-width ``hysteresis_pa``;
3. a first-order lag whose time constant grows with pressure (interpolated over
   ``tau_pressure_pa``/``tau_s``, larger volume and lower flow at high pressure);
4. a slew limit from choked valve flow (separate fill and exhaust rates);
5. hard limits: the true pressure stays in ``[0, supply_pressure_pa]``.

The measurement adds Gaussian sensor noise from a seeded generator. Everything is vectorised
over the ``n`` muscles (which may be several robots' muscles stacked). Parameters are the
``sim_plant`` node's plant parameters (``bip_ros.params.nodes.sim_plant``, shipped in
``config/plant.yaml``), read with :meth:`bip_ros.params.plant.PlantParams.load` (their one
home; re-exported here for the simulator's users).
"""
from __future__ import annotations

import numpy as np

from bip_ros.params.plant import PlantParams

__all__ = ['PlantParams', 'PamPlant']


class PamPlant:
    """``n`` valve + muscle channels stepped with measured time steps (nominally 500 Hz)."""

    def __init__(self, params: PlantParams | None = None, n: int = 27,
                 p0: np.ndarray | float = 0.0, seed: int | None = None) -> None:
        self.params = params if params is not None else PlantParams.load()
        self.n = int(n)
        self._rng = np.random.default_rng(self.params.seed if seed is None else seed)
        self._tp = np.asarray(self.params.tau_pressure_pa, dtype=float)
        self._ts = np.asarray(self.params.tau_s, dtype=float)
        cap = int(np.ceil(self.params.dead_time_s * self.params.rate_hz)) + 4
        self._buf = np.zeros((max(cap, 4), self.n))
        self._buf_t = np.full(self._buf.shape[0], -np.inf)
        self.reset(p0)

    # -- state -----------------------------------------------------------------------------
    def reset(self, p0: np.ndarray | float = 0.0) -> None:
        """Settle every channel at ``p0`` (scalar or (n,)): pressure, valve and buffer."""
        p = np.clip(np.broadcast_to(np.asarray(p0, dtype=float), (self.n,)), 0.0,
                    self.params.supply_pressure_pa).copy()
        self._p = p
        self._play = p.copy()
        self._t = 0.0
        self._buf[:] = p
        self._buf_t[:] = -np.inf
        self._head = 0       # index of the newest entry
        self._tail = 0       # index of the entry currently applied (delayed command)
        self._delayed = p.copy()

    @property
    def true_pressure(self) -> np.ndarray:
        """True muscle pressures (Pa), a copy."""
        return self._p.copy()

    @property
    def time(self) -> float:
        """Plant time (s) since the last reset."""
        return self._t

    def measure(self) -> np.ndarray:
        """A noisy pressure reading of the current state (Pa)."""
        sd = self.params.sensor_noise_std_pa
        if sd > 0:
            return self._p + sd * self._rng.standard_normal(self.n)
        return self._p.copy()

    # -- dynamics --------------------------------------------------------------------------
    def _push(self, t: float, cmd: np.ndarray) -> None:
        cap = self._buf.shape[0]
        nxt = (self._head + 1) % cap
        if nxt == self._tail:  # full (dt much smaller than nominal): grow, keep order
            order = (np.arange(cap) + self._tail) % cap
            self._buf = np.concatenate([self._buf[order], np.empty_like(self._buf)])
            self._buf_t = np.concatenate([self._buf_t[order], np.full(cap, np.inf)])
            self._head = (self._head - self._tail) % cap
            self._tail = 0
            cap *= 2
            nxt = self._head + 1
        self._buf[nxt] = cmd
        self._buf_t[nxt] = t
        self._head = nxt

    def _delayed_command(self) -> np.ndarray:
        cap = self._buf.shape[0]
        due = self._t - self.params.dead_time_s + 1e-9
        while self._tail != self._head:
            nxt = (self._tail + 1) % cap
            if self._buf_t[nxt] > due:
                break
            self._tail = nxt
        return self._buf[self._tail]

    def step(self, valve_cmd: np.ndarray, dt: float) -> np.ndarray:
        """Apply ``valve_cmd`` (n,) Pa for ``dt`` s; return the measured pressures (n,).

        The command is taken to have been issued at the start of the step. ``dt`` is the
        measured step; a non-finite or non-positive ``dt`` leaves the state unchanged.
        """
        prm = self.params
        cmd = np.asarray(valve_cmd, dtype=float)
        if cmd.shape != (self.n,):
            raise ValueError(f'valve_cmd must have shape ({self.n},), got {cmd.shape}')
        if not (np.isfinite(dt) and dt > 0):
            return self.measure()
        cmd = np.where(np.isfinite(cmd), cmd, self._delayed)  # a NaN command holds
        np.clip(cmd, 0.0, prm.supply_pressure_pa, out=cmd)
        self._push(self._t, cmd)
        self._t += dt
        target = self._delayed_command()
        self._delayed = target
        # hysteresis: play operator (the valve spool's backlash)
        h = prm.hysteresis_pa
        if h > 0:
            np.clip(self._play, target - h, target + h, out=self._play)
            target = self._play
        # pressure-dependent first-order lag, exact for constant tau over the step
        tau = np.interp(self._p, self._tp, self._ts)
        dp = (target - self._p) * -np.expm1(-dt / tau)
        # choked-flow slew limit
        np.clip(dp, -prm.max_exhaust_rate_pa_per_s * dt, prm.max_fill_rate_pa_per_s * dt, out=dp)
        self._p += dp
        np.clip(self._p, 0.0, prm.supply_pressure_pa, out=self._p)
        return self.measure()
