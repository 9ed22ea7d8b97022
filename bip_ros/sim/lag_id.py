"""Identify the pressure chain's lag (dead time + first-order lag per muscle).

Two sources, both ending in :func:`bip_ros.core.leadlag.identify`:

* :func:`identify_from_recordings`: the demonstrations' reference vs measured pressure (the
  training bags); the smoother that sits in front of the driver at run time is not in them,
  so its own lag is added: the demonstrations' reference is passed through the smoother
  (``AlphaBetaSmoother`` at its rate, the trajectory sampled and held as the node does) and
  the chain prediction -> smoothed reference -> measured is fitted as one FOPDT;
* :func:`identify_from_plant`: a short identification run on the plant model
  (``config/plant.yaml``) and the driver's PID (``config/pam_driver.yaml``): a ramp of every
  muscle from rest, through the smoother, the 500 Hz PID and the plant. It is what the
  default is when a model file carries no lag (:func:`resolve_lag`).
"""
from __future__ import annotations

import numpy as np

from bip_ros.core.leadlag import LagModel, identify
from bip_ros.core.smoother import AlphaBetaSmoother
from bip_ros.params import MuscleSet, load_node

__all__ = ['smoothed', 'identify_from_recordings', 'identify_from_plant', 'resolve_lag']

_PLANT_CACHE: dict = {}


def smoothed(ref_t: np.ndarray, ref: np.ndarray, rate_hz: float | None = None,
             alpha: float | None = None, beta: float | None = None,
             ) -> tuple[np.ndarray, np.ndarray]:
    """``ref`` (a prediction, linear in between samples) as the smoother node publishes it:
    sampled every ``1 / rate_hz`` s through the alpha-beta smoother (defaults: its config)."""
    p = load_node('smoother')
    rate = float(rate_hz if rate_hz is not None else p['rate_hz'])
    ab = AlphaBetaSmoother(float(alpha if alpha is not None else p['alpha']),
                           float(beta if beta is not None else p['beta']))
    t = np.arange(ref_t[0], ref_t[-1], 1.0 / rate)
    u = np.column_stack([np.interp(t, ref_t, ref[:, j]) for j in range(ref.shape[1])])
    ab.reset(u[0])
    out = np.vstack([u[:1]] + [ab.step(u[k], 1.0 / rate)[None] for k in range(1, len(t))])
    return t, out


def identify_from_recordings(recs, smoother: bool = True) -> LagModel:
    """The chain's FOPDT per muscle from demonstrations (``Recording`` objects): reference
    (the prediction's stand-in) against measured pressure; with ``smoother`` the run-time
    smoother's lag is included (see the module doc)."""
    pairs = [(np.asarray(r.reference_t, float), np.asarray(r.reference, float),
              np.asarray(r.state_t, float), np.asarray(r.state, float)) for r in recs]
    lm = identify(pairs, pairs[0][1].shape[1], source='demonstrations')
    return _add_smoother(lm, pairs) if smoother else lm


def _add_smoother(lm: LagModel, pairs) -> LagModel:
    """``lm`` plus the smoother's FOPDT, identified on the same references."""
    sp = []
    for ref_t, ref, _, _ in pairs:
        t, s = smoothed(ref_t, ref)
        sp.append((ref_t, ref, t, s))
    ls = identify(sp, ref.shape[1], source='smoother')
    return LagModel(lm.dead_time_s + ls.dead_time_s, lm.tau_s + ls.tau_s,
                    lm.source + ' + smoother')


def identify_from_plant(muscles: MuscleSet | None = None, step_pa: float = 60e3,
                        ramp_s: float = 1.0, seed: int = 0) -> LagModel:
    """A simulated identification run: each muscle ramps ``step_pa`` above rest in
    ``ramp_s`` (a handshake-sized move), through the smoother, the driver PID and the plant."""
    from bip_ros.control.pid import PidController, PidGains
    from bip_ros.sim.plant import PamPlant, PlantParams
    m = muscles if muscles is not None else MuscleSet.load()
    rest = np.asarray(m.rest_pa, float)
    t_end, t0 = 4.0, 0.5
    pred_t = np.arange(0.0, t_end, 0.01)
    s = np.clip((pred_t - t0) / ramp_s, 0.0, 1.0)[:, None]
    pred = rest[None] + s * np.minimum(step_pa, np.asarray(m.max_pa) - rest)[None]
    ref_t, ref = smoothed(pred_t, pred)
    plant_p = PlantParams.load()
    plant = PamPlant(plant_p, n=m.n, p0=rest, seed=seed)
    pid = PidController.from_gains(PidGains.load(), m.n)
    pid.reset(rest)
    dt = 1.0 / plant_p.rate_hz
    meas = plant.measure()
    st_t, st = [], []
    for i in range(int(round(t_end * plant_p.rate_hz))):
        t = i * dt
        k = max(int(np.searchsorted(ref_t, t + 1e-9, side='right')) - 1, 0)
        if i % 5 == 0:
            st_t.append(t)
            st.append(meas)
        meas = plant.step(pid.step(ref[k], meas, dt), dt)
    return identify([(pred_t, pred, np.asarray(st_t), np.asarray(st))], m.n,
                    min_span_pa=1.0, source='plant model (config/plant.yaml, pam_driver PID)')


def resolve_lag(model, muscles: MuscleSet | None = None) -> LagModel:
    """The model's lag (``BipModel.lag``) or, when it has none, the plant model's (cached)."""
    lag = getattr(model, 'lag', None)
    if lag is not None:
        return lag
    key = None if muscles is None else tuple(muscles.names)
    if key not in _PLANT_CACHE:
        _PLANT_CACHE[key] = identify_from_plant(muscles)
    return _PLANT_CACHE[key]
