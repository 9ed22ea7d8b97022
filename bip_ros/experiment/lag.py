"""Control lag and physical constraints of the closed loop (issue 13), measured per speed.

:func:`measure` runs new simulated partners (fast / normal / slow, not in the training set)
through the core closed loop (``sim.closed_loop.BipPolicy``) with lag compensation and the
feasibility projection on or off, and reports per speed: the median lag of the moving
muscles between the published prediction and the measured pressure (cross-correlation,
:mod:`bip_ros.core.lag`), the RMSE between them, the share of published samples outside the
reachable set (:mod:`bip_ros.core.feasible`), the Time-to-Completion and the final phase.
:func:`lag_interactions` does the same for the report's own BIP interactions and
:func:`plot_lag` draws the report's figure (predicted vs measured pressure of one moving
muscle, without and with the compensation).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from bip_ros.core.feasible import ReachableSet
from bip_ros.core.lag import LagStats, Trajectory, lag_stats, predicted_at

__all__ = ['RunLag', 'trajectories', 'interaction_lag', 'summarize_runs', 'measure',
           'lag_interactions', 'plot_lag', 'lag_section', 'lag_markdown', 'MEASURE_SPEEDS']

MEASURE_SPEEDS = ('fast', 'normal', 'slow')


@dataclass
class RunLag:
    """One closed-loop interaction and its lag statistics."""

    speed: str
    stats: LagStats
    ttc: float
    final_phase: float
    rec: object = None
    history: object = None
    truth: object = None          # (K, n) true pressure at rec.state_t (simulator), or None


def trajectories(history) -> list[Trajectory]:
    """The published trajectories of a ``PolicyHistory`` (recorded with its steps)."""
    return [Trajectory(s.t, np.asarray(s.times, float), np.asarray(s.controlled, float))
            for s in history.steps if s.times is not None]


def interaction_lag(rec, history, reach: ReachableSet, duration_s: float,
                    truth: np.ndarray | None = None) -> LagStats:
    """Lag, RMSE and reachability of one closed-loop interaction (window: go to the end);
    ``truth``: the plant's noise-free pressure at the state stamps (RMSE without the noise)."""
    trajs = trajectories(history)
    t0 = trajs[0].stamp if trajs else 0.0
    return lag_stats(trajs, rec.state_t, rec.state, (t0, duration_s), reach=reach,
                     start=np.asarray(rec.reference[0], float), truth=truth)


def summarize_runs(runs: list[RunLag], noise_pa: float | None = None,
                   ) -> dict[str, dict[str, float]]:
    """Per speed: median moving-muscle lag (s), mean RMSE (Pa), the part of it above the
    sensor noise (``sqrt(RMSE^2 - noise^2)``; ``noise_pa`` default: config/plant.yaml) and the
    RMSE against the true pressure (NaN without one), outside
    share, mean TTC, minimum final phase, number of runs."""
    if noise_pa is None:
        from bip_ros.params.plant import PlantParams
        noise_pa = float(PlantParams.load().sensor_noise_std_pa)
    out: dict[str, dict[str, float]] = {}
    for speed in dict.fromkeys(r.speed for r in runs):
        rs = [r for r in runs if r.speed == speed]
        lags = np.concatenate([r.stats.lag_s[r.stats.moving] for r in rs])
        lags = lags[np.isfinite(lags)]
        n_out = sum(r.stats.n_outside for r in rs)
        n_all = sum(r.stats.n_samples for r in rs)
        out[speed] = {'lag_s': float(np.median(lags)) if lags.size else float('nan'),
                      'rmse_pa': float(np.mean([r.stats.rmse_pa for r in rs])),
                      'rmse_above_noise_pa': float(np.mean(
                          [np.sqrt(max(r.stats.rmse_pa ** 2 - noise_pa ** 2, 0.0))
                           for r in rs])),
                      'rmse_true_pa': float(np.mean([r.stats.rmse_true_pa for r in rs])),
                      'outside_share': n_out / n_all if n_all else 0.0,
                      'outside': float(n_out), 'samples': float(n_all),
                      'ttc': float(np.mean([r.ttc for r in rs])),
                      'final_phase_min': float(min(r.final_phase for r in rs)),
                      'n': float(len(rs))}
    return out


def measure(model, sim, compensate: bool, seed: int = 0, n_new: int = 2,
            n_repetitions: int = 1, speeds=MEASURE_SPEEDS, duration_s: float = 10.0,
            config=None) -> list[RunLag]:
    """New partners at each speed through the core closed loop, features on/off."""
    from bip_ros.experiment.statistics import ttc
    from bip_ros.sim.closed_loop import BipPolicy, BipPolicyConfig
    from bip_ros.sim.protocol import bip_test_partners, run_interactions
    pairs = [(p, i) for p, i in bip_test_partners(seed=seed, n_trained=3, n_new=n_new,
                                                  speeds=speeds, n_repetitions=n_repetitions)
             if i['trained_participant'] == 'false']
    base = config if config is not None else BipPolicyConfig()
    cfg = replace(base, compensate_lag=compensate, feasible=compensate)
    policies = [BipPolicy(model, sim.muscles, cfg) for _ in pairs]
    truth: list = []
    recs = run_interactions([p for p, _ in pairs], policies, duration_s, sim=sim,
                            seed=seed + 2, infos=[i for _, i in pairs], truth=truth)
    reach = policies[0].reach
    out = []
    for rec, pol, tru in zip(recs, policies, truth):
        st = interaction_lag(rec, pol.history, reach, duration_s, tru)
        out.append(RunLag(rec.info['speed'], st, ttc(rec), float(pol.history.phase[-1]),
                          rec, pol.history, tru))
    return out


def lag_interactions(items, reach: ReachableSet, duration_s: float) -> dict:
    """Per-speed summary of the report's BIP interactions (``Interaction`` with a history)."""
    runs = [RunLag(it.speed, interaction_lag(it.rec, it.history, reach, duration_s), it.ttc,
                   float(it.history.phase[-1]) if it.history.phase else float('nan'))
            for it in items if it.kind == 'bip' and it.speed in MEASURE_SPEEDS
            and it.history is not None and it.history.steps
            and it.history.steps[0].times is not None]
    return summarize_runs(runs)


def _pick_muscle(run: RunLag) -> int:
    st = run.stats
    span = np.ptp(run.rec.state, axis=0)
    span[~st.moving] = -1
    return int(np.argmax(span))


def plot_lag(path: Path, before: RunLag, after: RunLag, names) -> Path:
    """Predicted (published) vs measured pressure of one moving muscle, before/after."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    j = _pick_muscle(before)
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for ax, run, title in ((axes[0], before, 'without compensation'),
                           (axes[1], after, 'with lag compensation + feasibility')):
        rec = run.rec
        trajs = trajectories(run.history)
        pred = predicted_at(trajs, rec.state_t, rec.state.shape[1])[:, j]
        ax.plot(rec.state_t, rec.state[:, j] / 1e3, color='0.5', label='measured')
        ax.plot(rec.state_t, pred / 1e3, 'b--', label='predicted (published)')
        ax.set_title(f'{title}: lag {run.stats.lag_s[j] * 1e3:.0f} ms, '
                     f'RMSE {run.stats.rmse_pa / 1e3:.1f} kPa (all muscles)', fontsize=9)
        ax.set_ylabel(f'{names[j]} (kPa)')
        ax.legend(fontsize=8, loc='lower right')
    axes[1].set_xlabel('time (s)')
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def lag_section(out: Path, exp, lag_features: bool | None) -> dict:
    """The report's lag section: the run's own BIP interactions (as run) and a before/after
    comparison on new partners (one per speed, features off / on), with the figure."""
    reach = ReachableSet.load(exp.sim.muscles)
    items = lag_interactions(exp.items, reach, exp.size.duration_s)
    off = measure(exp.model, exp.sim, False, seed=exp.seed, n_new=1,
                  duration_s=exp.size.duration_s)
    on = measure(exp.model, exp.sim, True, seed=exp.seed, n_new=1,
                 duration_s=exp.size.duration_s)
    pick = next(k for k, r in enumerate(off) if r.speed == 'normal')
    fig = plot_lag(Path(out) / 'lag.png', off[pick], on[pick], exp.sim.muscles.names)
    return {'features': 'default' if lag_features is None else
            ('on' if lag_features else 'off'), 'interactions': items,
            'off': summarize_runs(off), 'on': summarize_runs(on), 'figure': fig.name}


def _cells(r: dict) -> str:
    return (f'{r["lag_s"] * 1e3:.0f} ms | {r["rmse_pa"] / 1e3:.2f} kPa | '
            f'{int(r["outside"])} / {int(r["samples"])} | {r["ttc"]:.3f} | '
            f'{r["final_phase_min"]:.3f}')


def lag_markdown(lag: dict | None) -> list[str]:
    """The markdown of :func:`lag_section`'s result (nothing without one)."""
    if not lag:
        return []
    head = ('| | speed | lag (moving muscles, median) | RMSE pred vs meas | samples outside '
            'the reachable set | TTC | min final phase |')
    lines = ['## Control lag and physical constraints (issue 13)', '',
             'Lag: cross-correlation of the published prediction with the measured pressure '
             'over the moving period, median over the muscles that move; RMSE over the '
             'interaction, all muscles (the sensor noise alone is 0.8 kPa); reachable set: '
             'muscle limits, plant slew and smoother rate limit (bip_ros.core.feasible).', '',
             f'This run\'s BIP interactions (features {lag["features"]}):', '', head,
             '|---|---|---|---|---|---|---|']
    lines += [f'| run | {sp} | {_cells(r)} |' for sp, r in lag['interactions'].items()]
    lines += ['', 'New partners, without / with lag compensation + feasibility:', '', head,
              '|---|---|---|---|---|---|---|']
    for key in ('off', 'on'):
        lines += [f'| {key} | {sp} | {_cells(r)} |' for sp, r in lag[key].items()]
    lines += ['', f'![lag]({lag["figure"]})', '']
    return lines
