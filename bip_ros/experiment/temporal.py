"""The temporal sweep: how well each filter follows a partner in *time* (issue 11, item 5).

Held-out simulated partners (new participants, the 12 training trajectories, as in
``bip_ros.sim.heldout``) replay *time-warped* demonstrations: the robot's open-loop
trajectory and the partner's own clock both run on a demonstration time ``tau(t)``, so the
robot's recorded pressures stay the ground truth and the true phase is ``tau(t) / tau(end)``:

* ``speed``: ``tau = s t`` for a speed factor ``s`` (0.5 = half the demonstrations' pace, an
  interaction of 20 s; 2 = twice it, 5 s);
* ``pause_before`` / ``pause_mid``: ``tau`` stands still for ``p`` seconds before the robot
  starts (demonstration time 1 s, the human waits for it) or in the middle of the reach
  (demonstration time 2.5 s); the partner's tracking noise goes on;
* ``still``: a partner who never moves, the robot at rest; the true phase stays 0.

A pause of 0 s is the ``speed x1`` cell (the figure draws it at 0 on the pause axes).

Each filter (``ekf``, ``ebip``) replays the observed hand one sample at a time. At the
checkpoints 25/50/75/100 % it predicts what the robot would execute: the roll-out on the
sample time grid (``rollout(time_step=1/rate)``, held at its end), compared with the
remaining samples; at 100 % the prediction at the current phase against the last sample.
Unlike ``evaluate``'s phase-grid convention (docs/INTERFACES.md), this does not tell the
filter how many samples remain, so a wrong phase velocity costs what it costs the robot.
The ``oracle`` (:class:`bip_ros.core.evaluation.KnownPhaseOracle`) predicts at the true
phases of the remaining samples; ``prior`` is the prior mean trajectory run at the prior
phase velocity. Rows carry the means over the recordings of one scenario.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable, Sequence

import numpy as np

from bip_ros.core.evaluation import CHECKPOINTS, KnownPhaseOracle
from bip_ros.core.filters import make_filter
from bip_ros.core.metrics import checkpoint_counts, rmse
from bip_ros.core.model import BipModel

__all__ = ['FAMILIES', 'METHODS', 'Scenario', 'SweepConfig', 'TemporalRow', 'scenarios',
           'temporal_sweep', 'sweep_table', 'plot_sweep', 'score_replay', 'simulate_scenario',
           'true_phase']

FAMILIES = ('speed', 'pause_before', 'pause_mid', 'still')
METHODS = ('ekf', 'ebip', 'oracle', 'prior')
DEMO_S = 10.0               # length of a demonstration (s): the training protocol's window
ROBOT_START_S = 1.0         # the open-loop trajectories start here (demonstration time) ...
MID_REACH_S = 2.5           # ... and are halfway through their 3 s ramp here
RATE_HZ = 30.0


@dataclass(frozen=True)
class Scenario:
    """One cell of the sweep: a family and its value (speed factor, or pause in s)."""

    family: str
    value: float

    @property
    def name(self) -> str:
        if self.family == 'speed':
            return f'speed x{self.value:g}'
        if self.family == 'still':
            return 'still'
        return f'{self.family.replace("_", " ")} {self.value:g} s'

    def warp(self, t: float) -> float:
        """Demonstration time ``tau`` at wall time ``t`` (s)."""
        if self.family == 'speed':
            return self.value * t
        if self.family in ('pause_before', 'pause_mid'):
            at = ROBOT_START_S if self.family == 'pause_before' else MID_REACH_S
            return t if t <= at else max(at, t - self.value)
        return t

    @property
    def duration_s(self) -> float:
        if self.family == 'speed':
            return DEMO_S / self.value
        if self.family in ('pause_before', 'pause_mid'):
            return DEMO_S + self.value
        return DEMO_S

    def pause_window(self) -> tuple[float, float] | None:
        """Wall-time interval of the pause, if any."""
        if self.family not in ('pause_before', 'pause_mid') or self.value <= 0:
            return None
        at = ROBOT_START_S if self.family == 'pause_before' else MID_REACH_S
        return at, at + self.value


@dataclass(frozen=True)
class SweepConfig:
    """What the sweep runs. ``quick`` keeps a minute's worth (fewer cells and partners)."""

    seed: int = 0
    n_people: int = 2
    n_trajectories: int = 12
    speeds: tuple[float, ...] = (0.5, 0.67, 0.8, 1.0, 1.25, 1.5, 2.0)
    pauses_s: tuple[float, ...] = (1.0, 2.0, 3.0, 4.0)
    filters: tuple[str, ...] = ('ekf', 'ebip')
    filter_options: dict = field(default_factory=dict)   # {kind: {setting: value}}
    still: bool = True                                   # include the still partner

    @classmethod
    def quick(cls, seed: int = 0) -> 'SweepConfig':
        return cls(seed=seed, n_people=1, n_trajectories=6, speeds=(0.5, 1.0, 2.0),
                   pauses_s=(2.0, 4.0))

    @classmethod
    def for_report(cls, quick: bool, seed: int = 0) -> 'SweepConfig':
        """The sweep of ``bip-ros report``: the full sweep, or with ``--quick`` the default
        filter on two recordings per cell (about ten seconds)."""
        if not quick:
            return cls(seed=seed)
        return cls(seed=seed, n_people=1, n_trajectories=2, speeds=(0.5, 1.0, 2.0),
                   pauses_s=(2.0,), filters=('ekf',))


@dataclass(frozen=True)
class TemporalRow:
    """Means over the recordings of one scenario for one method.

    ``rmse_*`` are in Pa; ``velocity_frac`` is the lowest phase velocity during the pause
    over the prior's (pauses only, else NaN); ``travel_frac`` the largest move of the
    prediction at the current phase away from its first value, over a normal handshake's
    travel (RMS over muscles; meaningful for ``still``).
    """

    family: str
    value: float
    scenario: str
    method: str
    n: int
    phase_error_end: float
    rmse_25: float
    rmse_50: float
    rmse_75: float
    rmse_100: float
    velocity_frac: float = math.nan
    travel_frac: float = math.nan

    def rmse(self, checkpoint: int) -> float:
        return float(getattr(self, f'rmse_{checkpoint}'))


def scenarios(config: SweepConfig) -> list[Scenario]:
    """The cells: speeds, pauses before and mid-reach, and the still partner."""
    out = [Scenario('speed', float(s)) for s in config.speeds]
    for fam in ('pause_before', 'pause_mid'):
        out += [Scenario(fam, float(p)) for p in config.pauses_s]
    return out + ([Scenario('still', 0.0)] if config.still else [])


# ---------------------------------------------------------------------- simulation
class _Warped:
    """A robot policy or a partner whose clock is the scenario's demonstration time."""

    def __init__(self, inner, warp: Callable[[float], float]) -> None:
        self.inner, self.warp = inner, warp

    def __call__(self, t, hand_t=None, hand=None):          # robot policy
        return self.inner(self.warp(t), hand_t, hand)

    def sample(self, t, robot_hand=None):                    # partner
        return self.inner.sample(self.warp(t), robot_hand)


def simulate_scenario(scenario: Scenario, sim, policies, people, seed: int):
    """Recordings (one per trajectory x person) of ``scenario`` and their true phases."""
    from bip_ros.sim.partner import Partner
    from bip_ros.sim.protocol import OpenLoopPolicy, run_interactions
    partners, pols = [], []
    for j, pol in enumerate(policies):
        for i, person in enumerate(people):
            if scenario.family == 'still':
                rest = np.asarray(sim.muscles.rest_pa, float)
                partners.append(Partner(person, 'none', 'follow'))
                pols.append(OpenLoopPolicy(rest, rest))
            else:
                partners.append(_Warped(Partner(person, 'normal', 'follow'), scenario.warp))
                pols.append(_Warped(pol, scenario.warp))
    recs = run_interactions(partners, pols, scenario.duration_s, sim=sim, seed=seed)
    return [r.to_array(RATE_HZ) for r in recs]


def true_phase(scenario: Scenario, T: int) -> np.ndarray:
    """The true phase of each of ``T`` samples of ``scenario`` (demonstration time over its end)."""
    if scenario.family == 'still':
        return np.zeros(T)
    tau = np.array([scenario.warp(k / RATE_HZ) for k in range(T)])
    return tau / tau[-1]


# ---------------------------------------------------------------------- scoring
def _grid_prediction(filt, remaining: int, dt: float) -> np.ndarray:
    """The roll-out on the sample grid over the next ``remaining`` samples, held at its end."""
    r = filt.rollout(time_step=dt, lookahead_s=dt)
    pred = r.controlled[:remaining]
    if pred.shape[0] < remaining:
        pred = np.vstack([pred, np.repeat(pred[-1:], remaining - pred.shape[0], axis=0)])
    return pred


def score_replay(model: BipModel, data: np.ndarray, true_phase: np.ndarray, method: str,
                 pause: tuple[float, float] | None = None, rate_hz: float = RATE_HZ,
                 filter_options: dict | None = None) -> dict:
    """One recording, one method: ``phase_error_end``, ``rmse_*``, ``velocity_frac``,
    ``travel_frac`` (see :class:`TemporalRow`)."""
    T = data.shape[0]
    obs, ctl = model.observed_idx, model.controlled_idx
    dt = 1.0 / rate_hz
    counts = dict(zip(checkpoint_counts(T, CHECKPOINTS), CHECKPOINTS))
    out: dict = {'velocity_frac': math.nan}
    if method == 'prior':
        return _score_prior(model, data, true_phase, counts, dt)
    oracle = KnownPhaseOracle(model) if method == 'oracle' else None
    filt = None if oracle else make_filter(model, method, **(filter_options or {}))
    first, travel, vmin = None, 0.0, math.inf
    for k in range(T):
        if oracle:
            oracle.observe(data[k, obs], true_phase[k])
            now = oracle.predict(true_phase[k:k + 1])[0]
        else:
            filt.assimilate(data[k, obs], 0.0 if k == 0 else dt)
            now = filt.state_at_phase()[0]
            if pause is not None and pause[0] <= k * dt <= pause[1]:
                vmin = min(vmin, filt.phase_velocity)
        first = now if first is None else first
        travel = max(travel, float(np.sqrt(np.mean((now - first) ** 2))))
        c = counts.get(k + 1)
        if c is None:
            continue
        key = f'rmse_{int(round(c * 100))}'
        rem = T - (k + 1)
        if rem == 0:
            out[key] = rmse(now, data[-1, ctl])
        elif oracle:
            out[key] = rmse(oracle.predict(true_phase[k + 1:]), data[k + 1:, ctl])
        else:
            out[key] = rmse(_grid_prediction(filt, rem, dt), data[k + 1:, ctl])
    end = true_phase[-1] if oracle else filt.phase
    out['phase_error_end'] = abs(float(end) - float(true_phase[-1]))
    out['travel_frac'] = travel / _normal_travel(model)
    if pause is not None and filt is not None:
        out['velocity_frac'] = vmin / model.phase_velocity_mean
    return out


def _score_prior(model: BipModel, data, true_phase, counts, dt) -> dict:
    T, ctl = data.shape[0], model.controlled_idx
    phases = np.minimum(np.arange(T) * dt * model.phase_velocity_mean, 1.0)
    traj = _prior_at(model, phases)
    out = {'velocity_frac': math.nan}
    for n, c in counts.items():
        key = f'rmse_{int(round(c * 100))}'
        out[key] = rmse(traj[-1], data[-1, ctl]) if n == T else rmse(traj[n:], data[n:, ctl])
    out['phase_error_end'] = abs(float(phases[-1]) - float(true_phase[-1]))
    out['travel_frac'] = float(np.max(np.sqrt(np.mean((traj - traj[0]) ** 2, axis=1)))) \
        / _normal_travel(model)
    return out


def _prior_at(model: BipModel, phases: np.ndarray) -> np.ndarray:
    ctl, sl = model.controlled_idx, model.weight_slices()
    out = np.empty((phases.size, ctl.size))
    for j, d in enumerate(ctl):
        out[:, j] = model.bases[d].values(phases) @ model.mean_w[sl[d]]
    return model.from_scaled(out, ctl)


def _normal_travel(model: BipModel) -> float:
    """RMS over the controlled DoFs of the prior mean's move from phase 0 to 1 (Pa)."""
    ends = _prior_at(model, np.array([0.0, 1.0]))
    return max(float(np.sqrt(np.mean((ends[1] - ends[0]) ** 2))), 1e-12)


# ---------------------------------------------------------------------- the sweep
def train_sweep_model(seed: int = 0, sim=None, n_basis: int = 15) -> BipModel:
    """The model of the sweep: the simulated 108-demonstration training set."""
    from bip_ros.sim.protocol import Simulator, training_set
    sim = sim if sim is not None else Simulator.load(seed)
    train = training_set(seed=seed, sim=sim)
    names = ['hand_x', 'hand_y', 'hand_z'] + list(train[0].muscle_names)
    return BipModel.train([r.to_array() for r in train], slice(0, 3), dof_names=names,
                          n_basis=n_basis)


def temporal_sweep(config: SweepConfig | None = None, model: BipModel | None = None,
                   progress: Callable[[str], None] | None = None) -> list[TemporalRow]:
    """Run every scenario for every method; one :class:`TemporalRow` per (scenario, method)."""
    from bip_ros.sim.partner import make_participants
    from bip_ros.sim.protocol import TRAINING_END_POINTS, Simulator, training_trajectories
    cfg = config or SweepConfig()
    sim = Simulator.load(cfg.seed)
    model = model if model is not None else train_sweep_model(cfg.seed, sim)
    policies = training_trajectories(sim, TRAINING_END_POINTS[:cfg.n_trajectories], cfg.seed)
    people = make_participants(cfg.n_people, seed=cfg.seed + 1000, prefix='N')
    people = [replace(p, dropout_probability=0.0) for p in people]
    methods = tuple(cfg.filters) + ('oracle', 'prior')
    rows: list[TemporalRow] = []
    for sc in scenarios(cfg):
        if progress:
            progress(sc.name)
        datas = simulate_scenario(sc, sim, policies, people, cfg.seed + 1)
        for method in methods:
            scores = [score_replay(model, d, true_phase(sc, d.shape[0]), method,
                                   sc.pause_window(), RATE_HZ,
                                   cfg.filter_options.get(method)) for d in datas]
            mean = {k: float(np.mean([s[k] for s in scores])) for k in scores[0]}
            rows.append(TemporalRow(sc.family, sc.value, sc.name, method, len(scores), **mean))
    return rows


# ---------------------------------------------------------------------- output
def sweep_table(rows: Sequence[TemporalRow]) -> str:
    """A markdown table: one line per scenario, the methods side by side."""
    methods = [m for m in METHODS if any(r.method == m for r in rows)]
    by = {(r.scenario, r.method): r for r in rows}
    names = list(dict.fromkeys(r.scenario for r in rows))
    head = ['scenario', 'n'] + [f'end phase err {m}' for m in methods if m != 'oracle'] \
        + [f'RMSE {c} % ({"/".join(methods)})' for c in (25, 50, 75, 100)] \
        + ['min vel / prior (' + '/'.join(m for m in methods if m in ('ekf', 'ebip')) + ')',
           'still travel (' + '/'.join(m for m in methods if m != 'prior') + ')']
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for name in names:
        rs = [by.get((name, m)) for m in methods]
        first = next(r for r in rs if r is not None)
        cells = [name, str(first.n)]
        cells += [f'{r.phase_error_end:.3f}' for m, r in zip(methods, rs) if m != 'oracle' and r]
        for c in (25, 50, 75, 100):
            cells.append(' / '.join(f'{r.rmse(c):.0f}' for r in rs if r))
        vel = [f'{r.velocity_frac:.2f}' for m, r in zip(methods, rs)
               if r and m in ('ekf', 'ebip') and not math.isnan(r.velocity_frac)]
        cells.append(' / '.join(vel) if vel else '')
        cells.append(' / '.join(f'{100 * r.travel_frac:.1f} %' for m, r in zip(methods, rs)
                                if r and m != 'prior') if first.family == 'still' else '')
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def plot_sweep(rows: Sequence[TemporalRow], path) -> None:
    """One PNG: end-phase error and RMSE at 50 % against speed and pause length, per method."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fams = [f for f in ('speed', 'pause_before', 'pause_mid') if any(r.family == f for r in rows)]
    methods = [m for m in METHODS if any(r.method == m for r in rows)]
    colours = dict(zip(METHODS, ('tab:blue', 'tab:orange', 'tab:green', 'tab:grey')))
    fig, axes = plt.subplots(2, len(fams), figsize=(4.2 * len(fams), 6.5), squeeze=False)
    for j, fam in enumerate(fams):
        for m in methods:
            rs = [r for r in rows if r.family == fam and r.method == m]
            if fam != 'speed':              # pause 0 s is the speed x1 cell
                rs += [replace(r, value=0.0) for r in rows
                       if r.family == 'speed' and r.value == 1.0 and r.method == m]
            rs.sort(key=lambda r: r.value)
            if not rs:
                continue
            x = [r.value for r in rs]
            if m != 'oracle':
                axes[0, j].plot(x, [r.phase_error_end for r in rs], 'o-', label=m,
                                color=colours[m])
            axes[1, j].plot(x, [r.rmse_50 for r in rs], 'o-', label=m, color=colours[m])
        xlabel = 'speed factor' if fam == 'speed' else f'{fam.replace("_", " ")} (s)'
        axes[0, j].set_title(fam.replace('_', ' '))
        axes[0, j].set_ylabel('end-phase error')
        axes[1, j].set_ylabel('RMSE at 50 % (Pa)')
        axes[1, j].set_xlabel(xlabel)
        if fam == 'speed':
            for ax in axes[:, j]:
                ax.set_xscale('log', base=2)
        axes[0, j].axhline(0.05, color='grey', lw=0.8, ls=':')
        axes[1, j].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
