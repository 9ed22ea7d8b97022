"""``bip-ros report --out DIR``: the paper's handshake experiment (§IV) re-run in simulation.

Pipeline (ROS-free; with ``--graph`` the BIP interactions run through the node graph, see
``bip_ros.graph.report_graph``):

1. train a model on the simulated training set (``protocol.training_set``: 12 open-loop
   trajectories x 3 participants x 3 repetitions = 108 demonstrations; hand x/y/z observed,
   the 27 measured muscle pressures controlled);
2. test: the 3 training participants + 5 new ones, each 2 repetitions of
   - BIP (closed loop, ``sim.closed_loop.BipPolicy``) at speeds fast / normal / slow / none,
   - 4 static open-loop trajectories to new end points (the human follows at normal speed),
   = 128 interactions, plus one normal-speed BIP interaction per participant with an
   artificial pause at the start (the paper's pause case, not part of the 128);
3. write ``report.md`` (Time-to-Completion table like Table I, phase statistics, claims
   checked against the data, timing) and PNG figures into ``--out``.

``--quick`` shrinks every set (12 demonstrations, 1 trained + 1 new participant, one
repetition) so the whole report runs in seconds; the numbers are then only a smoke test.

``--graph`` runs the BIP and pause interactions (the same partners, speeds, goals and pauses)
one after the other through one running node graph instead of ``sim.closed_loop.BipPolicy``
(about 12 s each: 10 quick ones take ~2.5 min, the 72 full ones ~15 min); the static
open-loop scenarios involve no BIP and stay on the core simulator.
"""
from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

__all__ = ['ProtocolSize', 'FULL', 'QUICK', 'CLAIMS', 'TTC_THRESHOLD_M2', 'TTC_THRESHOLD_MPA2',
           'add_parser', 'cmd_report', 'build_report', 'recording_array']

TTC_WINDOW_S = 2.0
TTC_THRESHOLD_M2 = 1e-3      # variance threshold of every hand DoF (m^2), paper: "0.001 m"
TTC_THRESHOLD_MPA2 = 1e-3    # variance threshold of every muscle (MPa^2), paper: "0.001 MPa"
SIGNIFICANCE = 0.05
PHASE_TOLERANCE = 0.10       # "about the same" phase: medians within this of normal's
SPEEDS = ('fast', 'normal', 'slow', 'none')
MOVING = ('fast', 'normal', 'slow')
PERIODS = ('before', 'moving', 'after')
PERIOD_LABEL = {'before': 'before move', 'moving': 'moving', 'after': 'after move'}
PERIOD_COLOR = {'before': 'tab:red', 'moving': 'tab:green', 'after': 'tab:blue'}
STATIC_SPEED = 'normal'
INFERENCE_STEP = 16          # the 17th inference step (0-based index)
N_PREVIOUS = 15
CORR_WINDOW = 30             # sliding Pearson window: 1 s at 30 Hz


@dataclass(frozen=True)
class ProtocolSize:
    """How big each part of the experiment is."""

    n_trajectories: int = 12
    n_train_participants: int = 3
    n_train_repetitions: int = 3
    n_trained: int = 3
    n_new: int = 5
    n_repetitions: int = 2
    pause_s: float = 2.0
    duration_s: float = 10.0


FULL = ProtocolSize()
QUICK = ProtocolSize(n_trajectories=12, n_train_participants=1, n_train_repetitions=1,
                     n_trained=1, n_new=1, n_repetitions=1)

CLAIMS = (
    ('phase_speed', 'The phase at the end of each period (before move, moving, after move) is '
     'about the same for every speed, while the phase velocity scales with the speed '
     '(slow < normal < fast at the end of the moving period).',
     'phase_periods.png, phase_distributions.png'),
    ('velocity_variance', 'Larger phase-velocity estimates have a larger spread '
     '(spread across interactions at the end of the moving period: slow < normal < fast).',
     'phase_distributions.png'),
    ('no_movement', 'With no movement the phase velocity goes to 0, stopping the phase, and the '
     'robot does not engage (only minute pressure changes).', 'phase_periods.png'),
    ('pause', 'An artificial pause at the start is recovered from: the phase velocity is ~0 at '
     'the end of the pause and the phase estimates after the move match the no-pause case.',
     'phase_periods.png, phase_distributions.png'),
    ('ttc_new', "BIP's Time-to-Completion is below the static trajectories' for new participants "
     '(NT).', 'ttc.png, Table 1'),
    ('ttc_all', "BIP's mean Time-to-Completion is below the static trajectories' for all "
     'participants (All).', 'ttc.png, Table 1'),
    ('ttc_variance', 'The Time-to-Completion variance is smaller for the static trajectories '
     'than for BIP.', 'Table 1'),
    ('moves_earlier', 'The human begins moving earlier with BIP than with the static '
     'trajectories (earlier velocity peak).', 'hand_distributions.png'),
    ('correlations', 'With BIP every muscle actuated in training correlates with the hand '
     '(|r| > 0.5); in the static scenarios muscles that are not actuated do not.',
     'correlations.png'),
    ('histogram', 'Sliding-window correlation of a muscle that is un-actuated in the static '
     'scenarios with hand y: about Gaussian around 0 for static, bimodal at -1 and +1 for BIP.',
     'correlation_histogram.png'),
)


# ====================================================================== CLI
def add_parser(sub) -> None:
    import argparse
    p = sub.add_parser(
        'report', help="re-run the paper's handshake experiment in simulation and write a report",
        description="Train on the simulated 108-demonstration training set, run the paper's "
                    'test protocol (BIP closed loop vs static trajectories, 128 interactions) '
                    'and write report.md plus PNG figures.')
    p.add_argument('--out', required=True, help='folder for report.md and the figures')
    p.add_argument('--quick', action='store_true',
                   help='reduced protocol (12 demos, 2 test participants, 1 repetition)')
    p.add_argument('--seed', type=int, default=0, help='seed of every simulated set')
    p.add_argument('--graph', action='store_true',
                   help='run the BIP interactions through one running ROS node graph '
                        '(~12 s each; the static scenarios stay on the core simulator)')
    p.add_argument('--graph-backend', choices=('sim', 'internal'), default='sim',
                   help='--graph: sim = the sim_plant node over DDS (default); internal = the '
                        'plant inside pam_driver')
    p.add_argument('--graph-limit', type=int, default=None, help=argparse.SUPPRESS)
    p.add_argument('--phase-accel-noise', type=float, default=None, metavar='Q',
                   help='phase-acceleration noise of the closed-loop filter (1/s^3; default '
                        'sim.closed_loop.DEFAULT_PHASE_ACCEL_NOISE)')
    p.add_argument('--quiet', action='store_true', help='no progress lines')
    p.set_defaults(func=cmd_report)


def cmd_report(args) -> int:
    from bip_ros.cli import CliError

    graph = None
    limit = getattr(args, 'graph_limit', None)
    if limit is not None and not (args.graph and limit >= 1):
        raise CliError('--graph-limit needs --graph and a value >= 1')
    if args.graph:
        graph = {'backend': args.graph_backend, 'limit': limit}
    q = args.phase_accel_noise
    if q is not None and not (math.isfinite(q) and q >= 0):
        raise CliError(f'--phase-accel-noise must be a finite number >= 0, got {q}')
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise CliError(f'{out}: exists and is not a folder')
    out.mkdir(parents=True, exist_ok=True)
    try:
        result = build_report(out, quick=args.quick, seed=args.seed, phase_accel_noise=q,
                              log=None if args.quiet else _log, graph=graph)
    except RuntimeError as exc:
        if graph is None:
            raise
        raise CliError(f'--graph: {exc}') from None
    print(f'report: {result["report"]} ({len(result["figures"])} figures) in '
          f'{result["elapsed_s"]:.1f} s')
    return 0


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


# ====================================================================== data
def state_on_hand(rec) -> np.ndarray:
    """Measured pressures (Pa) interpolated onto the hand's time base, ``(T, n_muscles)``."""
    t, st = rec.state_t, rec.state
    idx = np.searchsorted(t, rec.hand_t, side='right') - 1
    idx = np.clip(idx, 0, t.size - 2)
    w = np.clip((rec.hand_t - t[idx]) / (t[idx + 1] - t[idx]), 0.0, 1.0)[:, None]
    return st[idx] * (1 - w) + st[idx + 1] * w


def _fill_nan(x: np.ndarray) -> np.ndarray:
    x = np.array(x, float)
    for j in range(x.shape[1]):
        bad = ~np.isfinite(x[:, j])
        if bad.any() and (~bad).any():
            x[bad, j] = np.interp(np.flatnonzero(bad), np.flatnonzero(~bad), x[~bad, j])
    return x


def recording_array(rec) -> np.ndarray:
    """``(T, 3 + n_muscles)``: hand x, y, z (m) then measured pressures (Pa) at 30 Hz."""
    return np.hstack([_fill_nan(rec.hand), state_on_hand(rec)])


def ttc(rec, rate_hz: float = 30.0) -> float:
    """Time-to-Completion of one interaction (ratio of its length, in (0, 1]).

    ``metrics.time_to_completion`` on the hand (m) and the measured pressures (MPa), applied
    from the first window in which something moves: read literally, the first still window is
    the one before the human reacts (every static trajectory would "complete" at 0). An
    interaction in which nothing ever moves gets the literal value (the first window).
    """
    from bip_ros.core.metrics import sliding_variance, time_to_completion
    groups = {'human': _fill_nan(rec.hand), 'robot': state_on_hand(rec) / 1e6}
    thr = {'human': TTC_THRESHOLD_M2, 'robot': TTC_THRESHOLD_MPA2}
    T = groups['human'].shape[0]
    window = max(int(round(TTC_WINDOW_S * rate_hz)), 1)
    moving = np.zeros(max(T - window + 1, 0), bool)
    for k, x in groups.items():
        moving |= np.any(sliding_variance(x, window) >= thr[k], axis=1)
    k0 = int(np.argmax(moving)) if moving.any() else 0
    r = time_to_completion({k: x[k0:] for k, x in groups.items()}, thr, rate_hz, TTC_WINDOW_S)
    if r >= 1.0:
        return 1.0
    return float(min(max((k0 + r * (T - k0 - 1)) / (T - 1), 1.0 / (T - 1)), 1.0))


@dataclass
class Interaction:
    """One test interaction with what the analysis needs."""

    kind: str                    # 'bip', 'static', 'pause'
    row: str                     # table row: 'BIP (fast)', 'Static (1)', ...
    speed: str
    participant: str
    trained: bool
    rec: object
    ttc: float = float('nan')
    history: object | None = None
    onset: float | None = None
    end: float | None = None
    goal: np.ndarray | None = None


# ====================================================================== experiment
def run_experiment(size: ProtocolSize, seed: int, phase_accel_noise: float | None,
                   log=None, graph: dict | None = None, out: Path | None = None) -> dict:
    """Train, run the static and BIP tests; ``graph`` (``{'backend', 'limit'}``) runs the BIP
    and pause interactions through the node graph (``bip_ros.graph.report_graph``), ``limit``
    keeping only the first ones (bip then pause order)."""
    from bip_ros.core.filter import FilterConfig
    from bip_ros.core.model import BipModel
    from bip_ros.sim.closed_loop import BipPolicy, BipPolicyConfig, DEFAULT_PHASE_ACCEL_NOISE
    from bip_ros.sim.protocol import (Simulator, bip_test_partners, run_interactions,
                                      static_test_set, training_set)

    say = log or (lambda m: None)
    timings = {}
    t0 = time.perf_counter()
    sim = Simulator.load(seed)
    demos = training_set(seed=seed, n_trajectories=size.n_trajectories,
                         n_participants=size.n_train_participants,
                         n_repetitions=size.n_train_repetitions, duration_s=size.duration_s,
                         sim=sim)
    timings['training set'] = time.perf_counter() - t0
    say(f'  {len(demos)} training demonstrations ({timings["training set"]:.1f} s)')
    t1 = time.perf_counter()
    names = ['hand_x', 'hand_y', 'hand_z', *sim.muscles.names]
    model = BipModel.train([recording_array(d) for d in demos], slice(0, 3), dof_names=names,
                           units=['m'] * 3 + ['Pa'] * sim.muscles.n, sample_rate_hz=30.0,
                           info={'source': 'bip-ros report', 'seed': seed})
    timings['training'] = time.perf_counter() - t1
    say(f'  model: {model.n_demos} demos, state dimension {model.state_dim} '
        f'({timings["training"]:.1f} s)')

    t1 = time.perf_counter()
    static = static_test_set(seed=seed, n_trained=size.n_trained, n_new=size.n_new,
                             speeds=(STATIC_SPEED,) * 4, n_repetitions=size.n_repetitions,
                             duration_s=size.duration_s, sim=sim)
    timings['static tests'] = time.perf_counter() - t1
    say(f'  {len(static)} static interactions ({timings["static tests"]:.1f} s)')

    t1 = time.perf_counter()
    q = DEFAULT_PHASE_ACCEL_NOISE if phase_accel_noise is None else phase_accel_noise
    bip = bip_test_partners(seed=seed, n_trained=size.n_trained, n_new=size.n_new,
                            speeds=SPEEDS, n_repetitions=size.n_repetitions)
    pause = bip_test_partners(seed=seed, n_trained=size.n_trained, n_new=size.n_new,
                              speeds=('normal',), n_repetitions=1, pause_s=size.pause_s)
    pairs = bip + pause
    graph_info = None
    if graph is not None and graph.get('limit'):
        pairs = pairs[:int(graph['limit'])]
    partners = [p for p, _ in pairs]
    infos = [dict(i) for _, i in pairs]
    n_bip = min(len(bip), len(pairs))
    if graph is None:
        policies = [BipPolicy(model, sim.muscles, BipPolicyConfig(filter=FilterConfig(
            phase_accel_noise=q, max_rollout_samples=300))) for _ in partners]
        recs = run_interactions(partners, policies, size.duration_s, sim=sim, seed=seed + 2,
                                infos=infos)
        histories = [pol.history for pol in policies]
        key = 'BIP tests'
    else:
        from bip_ros.graph.report_graph import GraphReportOptions, run_bip_graph
        gdir = Path(out if out is not None else '.') / 'graph'
        gdir.mkdir(parents=True, exist_ok=True)
        model_path = model.save(gdir / 'model.npz')
        say(f'  {n_bip} BIP + {len(pairs) - n_bip} pause interactions through the node graph '
            f'(~12 s each)')
        res = run_bip_graph(model_path, partners, infos, size.duration_s, q, sim.muscles,
                            gdir / 'logs', seed=seed,
                            options=GraphReportOptions(backend=graph.get('backend', 'sim')),
                            log=log)
        recs, histories = res['recs'], res['histories']
        graph_info = {**res['info'], 'stats': res['stats'], 'limit': graph.get('limit'),
                      'n_scenarios': len(bip) + len(pause)}
        key = 'BIP tests (graph)'
    timings[key] = time.perf_counter() - t1
    say(f'  {n_bip} BIP + {len(pairs) - n_bip} pause interactions ({timings[key]:.1f} s)')

    t1 = time.perf_counter()
    items: list[Interaction] = []
    for rec in static:
        k = int(rec.info['trajectory_id'][1:])
        items.append(Interaction('static', f'Static ({k})', rec.info['speed'],
                                 rec.info['participant'],
                                 rec.info['trained_participant'] == 'true', rec))
    for j, (rec, partner, hist) in enumerate(zip(recs, partners, histories)):
        kind = 'pause' if j >= len(bip) else 'bip'
        speed = rec.info['speed']
        items.append(Interaction(kind, f'BIP ({speed})' if kind == 'bip' else 'BIP (pause)',
                                 speed, rec.info['participant'],
                                 rec.info['trained_participant'] == 'true', rec,
                                 history=hist, onset=partner.onset_time,
                                 end=partner.end_time,
                                 goal=None if partner.goal is None else partner.goal.copy()))
    for it in items:
        it.ttc = ttc(it.rec)
    timings['TTC'] = time.perf_counter() - t1
    return {'sim': sim, 'model': model, 'demos': demos, 'items': items, 'timings': timings,
            'phase_accel_noise': q, 'size': size, 'graph': graph_info}


# ====================================================================== analysis
def _variance(x) -> float:
    x = np.asarray(x, float)
    return float(np.var(x, ddof=1)) if x.size > 1 else 0.0


def ttc_table(items: list[Interaction]) -> dict:
    """Table I: rows x {All, T, NT} -> mean, var, n, values, best/ns flags, p values."""
    from scipy.stats import mannwhitneyu

    rows = [f'BIP ({s})' for s in MOVING] + [f'Static ({k})' for k in range(1, 5)]
    subsets = {'All': lambda it: True, 'T': lambda it: it.trained, 'NT': lambda it: not it.trained}
    table: dict = {'rows': rows, 'cols': list(subsets), 'cells': {}}
    for col, keep in subsets.items():
        vals = {r: np.array([it.ttc for it in items if it.row == r and keep(it)]) for r in rows}
        means = {r: float(v.mean()) if v.size else float('nan') for r, v in vals.items()}
        finite = [r for r in rows if np.isfinite(means[r])]
        best = min(finite, key=lambda r: means[r]) if finite else None
        for r in rows:
            v = vals[r]
            p = float('nan')
            if best is not None and r != best and v.size and vals[best].size:
                p = float(mannwhitneyu(vals[best], v, alternative='two-sided').pvalue)
            table['cells'][(r, col)] = {
                'mean': means[r], 'var': _variance(v), 'n': int(v.size),
                'values': v.tolist(), 'best': r == best,
                'not_significant': r != best and np.isfinite(p) and p >= SIGNIFICANCE,
                'p_vs_best': p}
    return table


def period_ends(items: list[Interaction], duration_s: float) -> dict:
    """Per BIP/pause interaction: time of the end of each period (s)."""
    normal = [it for it in items if it.kind == 'bip' and it.speed == 'normal' and it.onset]
    med_on = float(np.median([it.onset for it in normal])) if normal else 0.5
    med_end = float(np.median([it.end for it in normal])) if normal else 2.5
    last = duration_s - 1.0 / 30.0
    out = {}
    for i, it in enumerate(items):
        if it.kind not in ('bip', 'pause'):
            continue
        if it.onset is None:          # no movement: the normal speed's period ends
            out[i] = {'before': med_on, 'moving': med_end, 'after': last}
        else:
            out[i] = {'before': it.onset, 'moving': min(it.end, last), 'after': last}
    return out


def phase_stats(items: list[Interaction], ends: dict) -> dict:
    """group (speed or 'pause') -> period -> {phase, phase_velocity, ...: array}."""
    out: dict = {}
    for i, t_end in ends.items():
        it = items[i]
        group = 'pause' if it.kind == 'pause' else it.speed
        for period, t in t_end.items():
            s = it.history.at(t)
            d = out.setdefault(group, {}).setdefault(period, {})
            for k in ('phase', 'phase_velocity', 'phase_std', 'phase_velocity_std'):
                d.setdefault(k, []).append(s[k])
    for g in out.values():
        for d in g.values():
            for k in d:
                d[k] = np.asarray(d[k], float)
    return out


def correlation_data(items: list[Interaction], demos, sim) -> dict:
    from bip_ros.core.metrics import pearson_matrix, sliding_pearson, sliding_variance

    static = [it for it in items if it.kind == 'static']
    bip = [it for it in items if it.kind == 'bip' and it.speed in MOVING]

    def matrix(group):
        mats = [np.abs(pearson_matrix(np.hstack([state_on_hand(it.rec), _fill_nan(it.rec.hand)])))
                for it in group]
        return np.mean(mats, axis=0)

    train_active = np.zeros(sim.muscles.n, bool)
    for d in demos:
        train_active |= np.ptp(d.reference, axis=0) > 0
    static_const = {}   # item index -> bool (n,) muscles with a constant reference
    for it in static:
        static_const[id(it)] = np.ptp(it.rec.reference, axis=0) == 0
    n_const = np.sum([c for c in static_const.values()], axis=0) if static else np.zeros(sim.muscles.n)
    # the paper's muscle: un-actuated in the static scenarios, actuated in training; the one
    # constant in most static interactions, ties broken by the largest training range
    train_range = np.max([np.ptp(d.reference, axis=0) for d in demos], axis=0)
    score = n_const * 1e9 + np.where(train_active, train_range, -1.0)
    muscle = int(np.argmax(score))
    never_trained = np.flatnonzero(~train_active)
    hist_static, hist_bip = [], []
    for it in static:
        if static_const[id(it)][muscle]:
            r = sliding_pearson(state_on_hand(it.rec)[:, muscle], _fill_nan(it.rec.hand)[:, 1],
                                CORR_WINDOW)
            hist_static.append(r[np.isfinite(r)])
    moving_bip = []
    for it in bip:
        hy = _fill_nan(it.rec.hand)[:, 1]
        r = sliding_pearson(state_on_hand(it.rec)[:, muscle], hy, CORR_WINDOW)
        ok = np.isfinite(r)
        hist_bip.append(r[ok])
        sd = np.sqrt(sliding_variance(hy, CORR_WINDOW)[:, 0])
        moving_bip.append(r[ok & (sd > 0.01)])
    cat = lambda xs: np.concatenate(xs) if xs else np.zeros(0)  # noqa: E731
    # per-interaction max |r| of each muscle against any hand axis
    def max_r(it):
        r = np.abs(pearson_matrix(np.hstack([state_on_hand(it.rec), _fill_nan(it.rec.hand)])))
        return r[:sim.muscles.n, sim.muscles.n:].max(axis=1)
    bip_max = np.array([max_r(it) for it in bip]) if bip else np.zeros((0, sim.muscles.n))
    st_unact = np.concatenate([max_r(it)[static_const[id(it)]] for it in static]) \
        if static else np.zeros(0)
    st_act = np.concatenate([max_r(it)[~static_const[id(it)]] for it in static]) \
        if static else np.zeros(0)
    return {'static': matrix(static) if static else None, 'bip': matrix(bip) if bip else None,
            'n_static': len(static), 'n_bip': len(bip), 'muscle': muscle,
            'muscle_name': sim.muscles.names[muscle],
            'muscle_static_constant': int(n_const[muscle]), 'n_static_total': len(static),
            'never_trained': [sim.muscles.names[i] for i in never_trained],
            'train_active': train_active,
            'hist_static': cat(hist_static), 'hist_bip': cat(hist_bip),
            'hist_bip_moving': cat(moving_bip),
            'bip_frac_trained_corr': float(np.mean(bip_max[:, train_active] > 0.5))
            if bip_max.size else float('nan'),
            'static_frac_unactuated_corr': float(np.mean(st_unact > 0.5))
            if st_unact.size else float('nan'),
            'static_frac_actuated_corr': float(np.mean(st_act > 0.5))
            if st_act.size else float('nan')}


def hand_profiles(items: list[Interaction]) -> dict:
    from scipy.signal import savgol_filter

    out = {}
    for kind, sel in (('BIP', lambda it: it.kind == 'bip' and it.speed in MOVING),
                      ('Static', lambda it: it.kind == 'static')):
        group = [it for it in items if sel(it)]
        if not group:
            continue
        T = min(it.rec.hand.shape[0] for it in group)
        pos = np.stack([_fill_nan(it.rec.hand[:T]) for it in group])        # (N, T, 3)
        dt = float(np.median(np.diff(group[0].rec.hand_t)))
        vel = savgol_filter(pos, 9, 2, deriv=1, delta=dt, axis=1)
        speed = np.linalg.norm(vel, axis=2)
        out[kind] = {'t': group[0].rec.hand_t[:T], 'pos_mean': pos.mean(0), 'pos_std': pos.std(0),
                     'vel_mean': vel.mean(0), 'vel_std': vel.std(0),
                     'speed_mean': speed.mean(0), 'n': len(group)}
    return out


# ====================================================================== claims
def _med(x) -> float:
    x = np.asarray(x, float)
    return float(np.median(x)) if x.size else float('nan')


def _fmt(x, d=3) -> str:
    return 'n/a' if x is None or not np.isfinite(x) else f'{x:.{d}f}'


def evaluate_claims(table: dict, stats: dict, items: list[Interaction], corr: dict,
                    hands: dict, prior_velocity: float, sim) -> list[dict]:
    """One row per entry of ``CLAIMS``: verdict ('holds' / 'does not hold' / 'not testable')
    and the evidence, all computed from the data."""
    rows = []

    def add(key, verdict, evidence):
        claim = next(c for c in CLAIMS if c[0] == key)
        rows.append({'key': key, 'claim': claim[1], 'figure': claim[2], 'verdict': verdict,
                     'evidence': evidence})

    # 1. phase same across speeds, velocity scales
    if all(s in stats for s in MOVING):
        diffs = {(s, p): abs(_med(stats[s][p]['phase']) - _med(stats['normal'][p]['phase']))
                 for s in ('fast', 'slow') for p in PERIODS}
        worst = max(diffs, key=diffs.get)
        same = diffs[worst] <= PHASE_TOLERANCE
        v = {s: _med(stats[s]['moving']['phase_velocity']) for s in MOVING}
        order = v['slow'] < v['normal'] < v['fast']
        ev = (f'median phase at the period ends (before/moving/after): ' + '; '.join(
            f'{s} ' + '/'.join(_fmt(_med(stats[s][p]['phase']), 2) for p in PERIODS)
            for s in MOVING) + f'. Largest difference from normal: {diffs[worst]:.2f} '
            f'({worst[0]}, {PERIOD_LABEL[worst[1]]}; tolerance {PHASE_TOLERANCE}). Median phase '
            f'velocity at the end of the moving period: ' + ', '.join(
                f'{s} {_fmt(v[s])} 1/s' for s in MOVING) + '.')
        if not same:
            s, p = worst
            ev += (f' Not the same: {s} reaches {_fmt(_med(stats[s][p]["phase"]), 2)} at the end '
                   f'of the {PERIOD_LABEL[p]} period; its median phase velocity there is '
                   f'{_fmt(_med(stats[s][p]["phase_velocity"]))} 1/s, i.e. the phase '
                   + ('stalled once the hand stopped.' if _med(stats[s][p]['phase_velocity'])
                      < 0.25 * prior_velocity else 'ran on at a different rate.'))
        if not order:
            ev += ' The phase velocity is not ordered by speed.'
        add('phase_speed', 'holds' if same and order else 'does not hold', ev)
        sd = {s: float(np.std(stats[s]['moving']['phase_velocity'])) for s in MOVING}
        ok = sd['slow'] < sd['normal'] < sd['fast']
        add('velocity_variance', 'holds' if ok else 'does not hold',
            'spread (std across interactions) of the phase velocity at the end of the moving '
            'period: ' + ', '.join(f'{s} {_fmt(sd[s])} 1/s' for s in MOVING)
            + ('' if ok else '; not ordered by speed') + '.')
    else:
        add('phase_speed', 'not testable', 'speeds missing')
        add('velocity_variance', 'not testable', 'speeds missing')

    # 3. no movement
    none_items = [it for it in items if it.kind == 'bip' and it.speed == 'none']
    normal_items = [it for it in items if it.kind == 'bip' and it.speed == 'normal']
    if none_items and 'none' in stats and normal_items:
        v_end = _med(stats['none']['after']['phase_velocity'])
        ph_end = _med(stats['none']['after']['phase'])
        ph_norm_before = _med(stats['normal']['before']['phase'])
        rest = np.asarray(sim.muscles.rest_pa, float)
        dev_none = _med([np.abs(it.rec.reference - rest).max() for it in none_items])
        dev_norm = _med([np.abs(it.rec.reference - rest).max() for it in normal_items])
        stops = v_end < 0.1 * prior_velocity and ph_end < ph_norm_before + PHASE_TOLERANCE
        still = dev_none < 0.1 * dev_norm
        ev = (f'no movement: median phase velocity at the end {_fmt(v_end, 4)} 1/s (prior '
              f'{_fmt(prior_velocity)} 1/s; stops if < 10 % of it), median final phase '
              f'{_fmt(ph_end, 2)} (normal speed before moving: {_fmt(ph_norm_before, 2)}); '
              f'largest reference change from rest {dev_none / 1e6:.4f} MPa vs '
              f'{dev_norm / 1e6:.4f} MPa at normal speed.')
        if not stops:
            ev += ' The phase did not stop.'
        if not still:
            ev += ' The robot moved more than 10 % of a normal handshake.'
        add('no_movement', 'holds' if stops and still else 'does not hold', ev)
    else:
        add('no_movement', 'not testable', 'no no-movement interactions')

    # 4. pause
    if 'pause' in stats and 'normal' in stats:
        v_pause = _med(stats['pause']['before']['phase_velocity'])
        d = {p: abs(_med(stats['pause'][p]['phase']) - _med(stats['normal'][p]['phase']))
             for p in ('moving', 'after')}
        v_move = _med(stats['pause']['moving']['phase_velocity'])
        low = v_pause < 0.25 * prior_velocity
        recovered = max(d.values()) <= PHASE_TOLERANCE and v_move > v_pause
        pause_s = next((float(it.rec.info.get('pause_s', 'nan')) for it in items
                        if it.kind == 'pause'), float('nan'))
        ev = (f'pause of {pause_s:g} s: median phase velocity at the end of the pause '
              f'{_fmt(v_pause, 4)} 1/s ({"<" if low else ">="} 25 % of the prior '
              f'{_fmt(prior_velocity)}), {_fmt(v_move)} 1/s at the end of the move; median phase '
              f'at the end of moving / after: {_fmt(_med(stats["pause"]["moving"]["phase"]), 2)}'
              f' / {_fmt(_med(stats["pause"]["after"]["phase"]), 2)} vs '
              f'{_fmt(_med(stats["normal"]["moving"]["phase"]), 2)} / '
              f'{_fmt(_med(stats["normal"]["after"]["phase"]), 2)} without pause.')
        if not low:
            ev += ' The phase velocity was not reduced during the pause.'
        if not recovered:
            ev += ' The phase after the move differs from the no-pause case by more than ' \
                  f'{PHASE_TOLERANCE}.'
        add('pause', 'holds' if low and recovered else 'does not hold', ev)
    else:
        add('pause', 'not testable', 'no pause interactions')

    # 5./6. TTC
    cells = table['cells']
    static_rows = [r for r in table['rows'] if r.startswith('Static')]
    bip_rows = [r for r in table['rows'] if r.startswith('BIP')]
    for key, col in (('ttc_new', 'NT'), ('ttc_all', 'All')):
        sm = {r: cells[(r, col)]['mean'] for r in static_rows}
        bm = {r: cells[(r, col)]['mean'] for r in bip_rows}
        if not all(np.isfinite(list(sm.values()))) or not np.isfinite(bm['BIP (normal)']):
            add(key, 'not testable', f'no {col} interactions')
            continue
        best_static = min(sm, key=sm.get)
        best = next(r for r in table['rows'] if cells[(r, col)]['best'])
        from scipy.stats import mannwhitneyu
        p = float(mannwhitneyu(cells[('BIP (normal)', col)]['values'],
                               cells[(best_static, col)]['values'],
                               alternative='less').pvalue)
        normal_below = bm['BIP (normal)'] < min(sm.values())
        ok = best in bip_rows and normal_below
        ev = (f'{col}: BIP means ' + ', '.join(f'{r[5:-1]} {_fmt(m, 3)}' for r, m in bm.items())
              + '; static means ' + ', '.join(f'{r[8:-1]} {_fmt(m, 3)}' for r, m in sm.items())
              + f'; smallest mean: {best}. BIP (normal) vs best static ({best_static}): one-sided '
              f'Mann-Whitney p = {_fmt(p, 4)} '
              f'({"significant" if p < SIGNIFICANCE else "not significant"} at {SIGNIFICANCE}).')
        if not ok:
            ev += (f' BIP (normal) is not below every static trajectory.' if not normal_below
                   else f' The smallest mean is a static trajectory ({best}).')
        add(key, 'holds' if ok else 'does not hold', ev)
    sv = float(np.mean([cells[(r, 'All')]['var'] for r in static_rows]))
    bv = float(np.mean([cells[(r, 'All')]['var'] for r in bip_rows]))
    add('ttc_variance', 'holds' if sv < bv else 'does not hold',
        f'mean TTC variance (All): static {sv:.5f}, BIP {bv:.5f}.'
        + ('' if sv < bv else ' The static variance is not smaller.'))

    # 8. moves earlier
    if 'BIP' in hands and 'Static' in hands:
        tp = {k: float(h['t'][int(np.argmax(h['speed_mean']))]) for k, h in hands.items()}
        add('moves_earlier', 'holds' if tp['BIP'] < tp['Static'] else 'does not hold',
            f'peak of the mean hand speed: BIP {tp["BIP"]:.2f} s, static {tp["Static"]:.2f} s.')
    else:
        add('moves_earlier', 'not testable', 'missing scenarios')

    # 9./10. correlations
    fb, fu, fa = (corr['bip_frac_trained_corr'], corr['static_frac_unactuated_corr'],
                  corr['static_frac_actuated_corr'])
    ok = fb > 0.9 and fu < 0.1
    add('correlations', 'holds' if ok else 'does not hold',
        f'share of (interaction, muscle) pairs with max |r| against a hand axis > 0.5: BIP, '
        f'muscles actuated in training {_fmt(fb, 2)}; static, un-actuated muscles {_fmt(fu, 2)}; '
        f'static, actuated muscles {_fmt(fa, 2)} (holds if BIP > 0.9 and static un-actuated '
        f'< 0.1).')
    hs, hb = corr['hist_static'], corr['hist_bip']
    if hs.size and hb.size:
        s_mean = float(np.mean(hs))
        s_ext = float(np.mean(np.abs(hs) > 0.8))
        b_pos, b_neg = float(np.mean(hb > 0.8)), float(np.mean(hb < -0.8))
        gauss = abs(s_mean) < 0.2 and s_ext < 0.05
        # a peak at each end: the outer bin [0.8, 1] holds more windows per unit r than the
        # shoulder (0.4, 0.8), on both sides, and the ends hold 3x the static share
        dens = lambda lo, hi: float(np.mean((hb > lo) & (hb <= hi))) / (hi - lo)  # noqa: E731
        peak_pos = dens(0.8, 1.0) > dens(0.4, 0.8)
        peak_neg = dens(-1.0, -0.8) > dens(-0.8, -0.4)
        bimodal = peak_pos and peak_neg and (b_pos + b_neg) > 3 * max(s_ext, 0.01)
        ev = (f'muscle {corr["muscle_name"]} (constant in {corr["muscle_static_constant"]} of '
              f'{corr["n_static_total"]} static interactions): static mean r {s_mean:.2f}, '
              f'share |r| > 0.8 {s_ext:.2f}; BIP share r > 0.8 {b_pos:.2f}, r < -0.8 {b_neg:.2f} '
              f'(Gaussian-like: |mean| < 0.2 and < 5 % beyond 0.8; bimodal: at each end the '
              f'[0.8, 1] bin is denser than (0.4, 0.8), and the ends hold > 3x the static share '
              f'(min 1 %)).')
        if not gauss:
            ev += ' The static histogram is not centred noise.'
        if not bimodal:
            hm = corr['hist_bip_moving']
            ev += (f' The BIP histogram is not bimodal at the ends: only {hm.size / hb.size:.0%} '
                   f'of the BIP windows see the hand y move (std > 1 cm); in those '
                   f'{np.mean(np.abs(hm) > 0.8):.0%} have |r| > 0.8, the rest correlate '
                   f'pressure noise with tracking noise.' if hm.size else
                   ' The BIP histogram is not bimodal at the ends.')
        add('histogram', 'holds' if gauss and bimodal else 'does not hold', ev)
    else:
        add('histogram', 'not testable',
            f'muscle {corr["muscle_name"]} is un-actuated in no static interaction')
    order = {c[0]: i for i, c in enumerate(CLAIMS)}
    return sorted(rows, key=lambda r: order[r['key']])


# ====================================================================== figures
def _plt():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _gauss(ax, mu, sd, color, label, lo, hi):
    x = np.linspace(lo, hi, 400)
    sd = max(sd, (hi - lo) / 400)
    ax.plot(x, np.exp(-0.5 * ((x - mu) / sd) ** 2) / (sd * math.sqrt(2 * math.pi)), color=color,
            label=label)


def fig_ttc(path, table, items):
    plt = _plt()
    rows = table['rows']
    fig, ax = plt.subplots(figsize=(8, 4))
    data = [[it.ttc for it in items if it.row == r] for r in rows]
    ax.boxplot([d if d else [np.nan] for d in data], showmeans=True)
    ax.set_xticks(range(1, len(rows) + 1), rows, rotation=20)
    for i, r in enumerate(rows):
        tr = [it.ttc for it in items if it.row == r and it.trained]
        nt = [it.ttc for it in items if it.row == r and not it.trained]
        ax.scatter(np.full(len(tr), i + 0.8), tr, s=10, c='tab:orange', label='T' if i == 0 else None)
        ax.scatter(np.full(len(nt), i + 1.2), nt, s=10, c='tab:purple', label='NT' if i == 0 else None)
    ax.set_ylabel('Time-to-Completion (ratio of the 10 s trajectory)')
    ax.set_ylim(0, 1)
    ax.legend(loc='upper right')
    ax.set_title('Time-to-Completion per scenario (lower is better)')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _representative(items, kind, speed):
    group = [it for it in items if it.kind == kind and (speed is None or it.speed == speed)]
    return group[0] if group else None


def fig_phase_periods(path, items, ends):
    """Paper Fig. (distributions): per speed + pause: hand x with periods, phase and phase
    velocity densities at the period ends, for one interaction each."""
    plt = _plt()
    cols = [('bip', s) for s in SPEEDS] + [('pause', 'normal')]
    fig, axes = plt.subplots(3, len(cols), figsize=(3.2 * len(cols), 8), squeeze=False)
    index = {id(it): i for i, it in enumerate(items)}
    for c, (kind, speed) in enumerate(cols):
        it = _representative(items, kind, speed)
        ax0, ax1, ax2 = axes[:, c]
        title = f'{speed}' if kind == 'bip' else 'normal + pause'
        if it is None:
            ax0.set_title(f'{title}: none')
            continue
        e = ends[index[id(it)]]
        t = it.rec.hand_t
        ax0.plot(t, it.rec.hand[:, 0], color='k', lw=1)
        starts = {'before': 0.0, 'moving': e['before'], 'after': e['moving']}
        for p in PERIODS:
            ax0.axvspan(starts[p], e[p], color=PERIOD_COLOR[p], alpha=0.2)
        ax0.set_title(f'{title} ({it.participant})')
        ax0.set_xlabel('time (s)')
        ax0.set_ylabel('hand x (m)')
        for p in PERIODS:
            s = it.history.at(e[p])
            _gauss(ax1, s['phase'], s['phase_std'], PERIOD_COLOR[p], f'end of {PERIOD_LABEL[p]}',
                   0, 1.1)
            _gauss(ax2, s['phase_velocity'], s['phase_velocity_std'], PERIOD_COLOR[p],
                   f'end of {PERIOD_LABEL[p]}', -0.05, 0.5)
        ax1.set_xlabel('phase')
        ax1.set_ylabel('density (1/phase)')
        ax2.set_xlabel('phase velocity (1/s)')
        ax2.set_ylabel('density (s)')
        if c == 0:
            ax1.legend(fontsize=7)
    fig.suptitle('Estimated phase and phase velocity at the end of each period (one interaction '
                 'each)')
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def fig_phase_distributions(path, stats):
    """Paper Fig. (phase distributions): left all speeds at the end of moving; right pause."""
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5))
    colors = {'fast': 'tab:red', 'normal': 'tab:green', 'slow': 'tab:blue', 'none': 'tab:gray'}
    for s in SPEEDS:
        if s not in stats:
            continue
        label = s if s != 'none' else 'none (at normal\'s period end)'
        axes[0, 0].hist(stats[s]['moving']['phase'], bins=np.linspace(0, 1, 41), alpha=0.5,
                        color=colors[s], label=label)
        axes[1, 0].hist(stats[s]['moving']['phase_velocity'], bins=np.linspace(0, 0.5, 41),
                        alpha=0.5, color=colors[s], label=label)
    axes[0, 0].set_title('end of the moving period, all interactions')
    axes[0, 0].set_xlabel('phase')
    axes[1, 0].set_xlabel('phase velocity (1/s)')
    for ax in axes[:, 0]:
        ax.set_ylabel('interactions')
        ax.legend(fontsize=8)
    if 'pause' in stats:
        for p in PERIODS:
            axes[0, 1].hist(stats['pause'][p]['phase'], bins=np.linspace(0, 1, 41), alpha=0.6,
                            color=PERIOD_COLOR[p], label=f'end of {PERIOD_LABEL[p]}')
            axes[1, 1].hist(stats['pause'][p]['phase_velocity'], bins=np.linspace(0, 0.5, 41),
                            alpha=0.6, color=PERIOD_COLOR[p], label=f'end of {PERIOD_LABEL[p]}')
    axes[0, 1].set_title('normal speed with an artificial pause, all participants')
    axes[0, 1].set_xlabel('phase')
    axes[1, 1].set_xlabel('phase velocity (1/s)')
    for ax in axes[:, 1]:
        ax.set_ylabel('interactions')
        if ax.get_legend_handles_labels()[0]:     # no pause interactions (--graph-limit)
            ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def pick_trajectory_cases(items):
    """(normal, fast with a similar end point, fast with a different end point)."""
    normal = [it for it in items if it.kind == 'bip' and it.speed == 'normal']
    fast = [it for it in items if it.kind == 'bip' and it.speed == 'fast']
    if not normal or not fast:
        return []
    pairs = [(np.linalg.norm(n.goal - f.goal), n, f) for n in normal for f in fast]
    _, n, f = min(pairs, key=lambda x: x[0])
    other = max(fast, key=lambda g: np.linalg.norm(g.goal - f.goal))
    return [('normal', n), ('fast', f), ('fast, other end point', other)]


def inference_step(steps) -> int:
    """The step about 50 % through the interaction: the paper's 17th step, or the first step
    at phase >= 0.5 when that comes earlier (in simulation the phase reaches ~1 by the 17th
    step, 5.3 s, and the trajectory would be a single point)."""
    half = next((j for j, st in enumerate(steps) if st.phase >= 0.5), len(steps) - 1)
    return max(min(INFERENCE_STEP, half, len(steps) - 1), 0)


def fig_predicted(path, items, muscle, muscle_name):
    plt = _plt()
    cases = pick_trajectory_cases(items)
    fig, axes = plt.subplots(len(cases) or 1, 1, figsize=(8, 3 * max(len(cases), 1)),
                             squeeze=False)
    for ax, (label, it) in zip(axes[:, 0], cases):
        steps = it.history.steps
        k = inference_step(steps)
        first = max(0, k - N_PREVIOUS)
        for j in range(first, k):
            st = steps[j]
            ax.plot(st.t + st.times, st.controlled[:, muscle] / 1e6, 'r--', lw=0.7, alpha=0.6,
                    label=f'previous {k - first} predictions' if j == first else None)
        st = steps[k]
        ax.plot(st.t + st.times, st.controlled[:, muscle] / 1e6, 'b--', lw=1.8,
                label=f'prediction at step {k + 1} (t = {st.t:.2f} s, phase {st.phase:.2f})')
        ax.plot(it.rec.state_t, it.rec.state[:, muscle] / 1e6, color='gray', lw=1.2,
                label='measured pressure')
        ax.set_xlim(0, it.rec.hand_t[-1])
        ax.set_ylabel(f'{muscle_name} (MPa)')
        ax.set_xlabel('time (s)')
        ax2 = ax.twinx()
        ax2.plot(it.rec.hand_t, it.rec.hand[:, 0], color='tab:orange', lw=1.2, label='human x')
        ax2.set_ylabel('human hand x (m)', color='tab:orange')
        g = it.goal
        ax.set_title(f'{label}: {it.participant}, end point ({g[0]:.2f}, {g[1]:.2f}, {g[2]:.2f}) m')
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, fontsize=7, loc='center right')
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def fig_correlations(path, corr, names):
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(13, 6))
    labels = [*names, 'hand x', 'hand y', 'hand z']
    for ax, key, title in ((axes[0], 'static', 'static'), (axes[1], 'bip', 'BIP')):
        m = corr[key]
        if m is None:
            ax.set_title(f'{title}: none')
            continue
        im = ax.imshow(m, vmin=0, vmax=1, cmap='viridis')
        ax.set_title(f'{title}: mean |Pearson r| over {corr["n_" + key]} interactions')
        ax.set_xticks(range(len(labels)), labels, rotation=90, fontsize=5)
        ax.set_yticks(range(len(labels)), labels, fontsize=5)
    fig.colorbar(im, ax=axes, shrink=0.8, label='|r| (dimensionless)')
    fig.savefig(path, dpi=110, bbox_inches='tight')
    plt.close(fig)


def fig_histogram(path, corr):
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharex=True)
    bins = np.linspace(-1, 1, 41)
    for ax, key, title in ((axes[0], 'hist_static', 'static (muscle un-actuated)'),
                           (axes[1], 'hist_bip', 'BIP')):
        ax.hist(corr[key], bins=bins, color='tab:blue' if key == 'hist_bip' else 'tab:gray')
        ax.set_title(f'{title}: {corr[key].size} windows')
        ax.set_xlabel(f'Pearson r ({corr["muscle_name"]} vs hand y, {CORR_WINDOW}-sample window)')
        ax.set_ylabel('windows')
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def fig_hands(path, hands):
    plt = _plt()
    fig, axes = plt.subplots(3, 2, figsize=(10, 8), sharex=True)
    colors = {'BIP': 'tab:blue', 'Static': 'tab:red'}
    for kind, h in hands.items():
        for a in range(3):
            for c, (m, s, unit) in enumerate((('pos_mean', 'pos_std', 'm'),
                                              ('vel_mean', 'vel_std', 'm/s'))):
                ax = axes[a, c]
                mu, sd = h[m][:, a], h[s][:, a]
                ax.plot(h['t'], mu, color=colors[kind], label=f'{kind} (n = {h["n"]})')
                ax.fill_between(h['t'], mu - sd, mu + sd, color=colors[kind], alpha=0.2)
                ax.set_ylabel(f'hand {"xyz"[a]} {"position" if c == 0 else "velocity"} ({unit})')
    for ax in axes[-1]:
        ax.set_xlabel('time (s)')
    axes[0, 0].legend()
    fig.suptitle('Human hand, mean ± std over interactions')
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# ====================================================================== report
def _ttc_markdown(table) -> list[str]:
    cols = table['cols']
    head = '| scenario | ' + ' | '.join(f'Mean ({c}) | Var ({c})' for c in cols) + ' |'
    lines = [head, '|' + '---|' * (1 + 2 * len(cols))]
    for r in table['rows']:
        cells = []
        for c in cols:
            cell = table['cells'][(r, c)]
            m = _fmt(cell['mean'], 4)
            if cell['best']:
                m = f'**{m}** ▼'
            elif cell['not_significant']:
                m = f'_{m}_ ≈'
            cells += [m, _fmt(cell['var'], 4)]
        lines.append(f'| {r} | ' + ' | '.join(cells) + ' |')
    return lines


def _phase_markdown(stats) -> list[str]:
    lines = ['| group | period end | phase, median [IQR] | phase velocity (1/s), median [IQR] | n |',
             '|---|---|---|---|---|']
    for g in (*SPEEDS, 'pause'):
        if g not in stats:
            continue
        for p in PERIODS:
            d = stats[g][p]

            def q(x, dig):
                a, b, c = np.percentile(x, [25, 50, 75])
                return f'{b:.{dig}f} [{a:.{dig}f}, {c:.{dig}f}]'
            lines.append(f'| {g} | {PERIOD_LABEL[p]} | {q(d["phase"], 2)} | '
                         f'{q(d["phase_velocity"], 3)} | {d["phase"].size} |')
    return lines


def build_report(out: Path, quick: bool = False, seed: int = 0,
                 phase_accel_noise: float | None = None, log=None,
                 graph: dict | None = None) -> dict:
    """Run the experiment and write ``out/report.md`` + figures; returns paths and numbers.

    ``graph``: ``{'backend': 'sim'|'internal', 'limit': int|None}`` runs the BIP interactions
    through the node graph (see ``run_experiment``)."""
    t_start = time.perf_counter()
    say = log or (lambda m: None)
    size = QUICK if quick else FULL
    say(f'bip-ros report ({"quick" if quick else "full"} protocol, seed {seed}'
        f'{", BIP through the node graph" if graph is not None else ""})')
    exp = run_experiment(size, seed, phase_accel_noise, log, graph=graph, out=Path(out))
    items, sim, model = exp['items'], exp['sim'], exp['model']
    t1 = time.perf_counter()
    table = ttc_table(items)
    ends = period_ends(items, size.duration_s)
    stats = phase_stats(items, ends)
    corr = correlation_data(items, exp['demos'], sim)
    hands = hand_profiles(items)
    claims = evaluate_claims(table, stats, items, corr, hands, model.phase_velocity_mean, sim)
    # muscle for the trajectory figure: the widest pressure spread over the BIP end points
    bipm = [it for it in items if it.kind == 'bip' and it.speed in MOVING]
    ends_p = np.array([it.rec.reference[-1] for it in bipm]) if bipm else None
    traj_muscle = int(np.argmax(np.ptp(ends_p, axis=0))) if ends_p is not None else 0
    exp['timings']['analysis'] = time.perf_counter() - t1

    t1 = time.perf_counter()
    figures = {
        'ttc.png': lambda p: fig_ttc(p, table, items),
        'phase_periods.png': lambda p: fig_phase_periods(p, items, ends),
        'phase_distributions.png': lambda p: fig_phase_distributions(p, stats),
        'predicted_trajectory.png': lambda p: fig_predicted(p, items, traj_muscle,
                                                            sim.muscles.names[traj_muscle]),
        'correlations.png': lambda p: fig_correlations(p, corr, sim.muscles.names),
        'correlation_histogram.png': lambda p: fig_histogram(p, corr),
        'hand_distributions.png': lambda p: fig_hands(p, hands),
    }
    for name, draw in figures.items():
        draw(out / name)
    exp['timings']['figures'] = time.perf_counter() - t1
    say(f'  analysis {exp["timings"]["analysis"]:.1f} s, figures {exp["timings"]["figures"]:.1f} s')

    n_test = sum(1 for it in items if it.kind in ('bip', 'static'))
    elapsed = time.perf_counter() - t_start
    summary = {
        'quick': quick, 'seed': seed, 'protocol': asdict(size), 'n_test_interactions': n_test,
        'n_pause_interactions': sum(1 for it in items if it.kind == 'pause'),
        'n_training_demos': len(exp['demos']), 'phase_accel_noise': exp['phase_accel_noise'],
        'ttc': {f'{r}|{c}': {k: v for k, v in cell.items()}
                for (r, c), cell in table['cells'].items()},
        'ttc_incomplete': int(sum(1 for it in items if it.ttc >= 1.0)),
        'phase': {g: {p: {k: np.asarray(v).tolist() for k, v in d.items()}
                      for p, d in per.items()} for g, per in stats.items()},
        'claims': [{k: v for k, v in c.items()} for c in claims],
        'trajectory_muscle': sim.muscles.names[traj_muscle],
        'histogram_muscle': corr['muscle_name'],
        'timings_s': exp['timings'], 'elapsed_s': elapsed,
        'runner': 'graph' if exp['graph'] is not None else 'core',
        'graph': exp['graph'],
    }
    (out / 'report.json').write_text(json.dumps(summary, indent=1, default=float))
    md = _markdown(summary, table, stats, claims, corr, exp, traj_muscle, sim, n_test, elapsed)
    (out / 'report.md').write_text(md)
    return {'report': out / 'report.md', 'figures': [out / n for n in figures],
            'elapsed_s': elapsed, 'table': table, 'claims': claims, 'stats': stats,
            'summary': summary}


def _graph_markdown(gi: dict) -> list[str]:
    st = gi['stats']
    n = gi['n_interactions']
    per = np.array([s['wall_s'] for s in st]) if st else np.zeros(1)
    gaps = max((s['max_hand_gap_s'] for s in st), default=float('nan'))
    delay = np.array([s['start_delay_s'] for s in st]) if st else np.zeros(1)
    lim = (f' **Limited** to the first {n} of the {gi["n_scenarios"]} BIP + pause scenarios '
           '(`--graph-limit`): groups that are missing make their claims "not testable".'
           if gi.get('limit') else '')
    bad = {k: v for k, v in gi['exit_codes'].items() if v not in (0, None)}
    return [
        f'- **Runner: the ROS node graph.** The {n} BIP/pause interactions ran one after the '
        f'other through one running graph ({", ".join(gi["nodes"])} as processes, '
        f'`--graph-backend {gi["backend"]}`, ROS_DOMAIN_ID {gi["domain_id"]}; start-up '
        f'{gi["startup_s"]:.1f} s, {per.mean():.1f} s per interaction, '
        f'{gi["elapsed_s"]:.0f} s in all). Per interaction: `/bip_node/reset`, wait for the '
        f"robot at rest, sim_partner's `scenario` parameter set to the exact partner of the "
        f'core path (same participant parameters, speed, goal, pause and seed), '
        f'`/bip_node/start` at its go signal (median {np.median(delay) * 1e3:.0f} ms late), '
        f'then 10 s of `/human/right_hand`, `/bip/phase`, `/bip/trajectory`, `/pam/reference` '
        f'and `/pam/state` from the monitor. The hand is resampled onto the 30 Hz grid of the '
        f'core path (largest gap between received hand samples {gaps * 1e3:.0f} ms); the '
        f'phase rows are the `/bip/phase` messages, the inference steps the '
        f'`/bip/trajectory` messages. The model is the one trained above (`graph/model.npz`); '
        f"bip_node's filter noise, 3 Hz re-plans and 0.1 s steps match the core path, while "
        f'the smoother node also rate-limits (`max_rate_fraction`). The static scenarios '
        f'are open loop (no BIP) and stay on the core simulator. Shutdown: '
        f'{"clean" if not bad else "exit codes " + json.dumps(bad)}; logs: `graph/logs`.'
        + lim]


def _markdown(summary, table, stats, claims, corr, exp, traj_muscle, sim, n_test, elapsed):
    size = exp['size']
    gi = exp.get('graph')
    cmd = 'bip-ros report --out DIR' + (' --quick' if summary['quick'] else '') + \
        (f' --seed {summary["seed"]}' if summary['seed'] else '') + \
        ((' --graph' + (f' --graph-backend {gi["backend"]}' if gi['backend'] != 'sim' else '')
          + (f' --graph-limit {gi["limit"]}' if gi['limit'] else '')) if gi else '')
    held = sum(c['verdict'] == 'holds' for c in claims)
    L = [f'# BIP handshake experiment in simulation{" (quick protocol)" if summary["quick"] else ""}',
         '',
         f'Regenerate with `{cmd}`; this run took **{elapsed:.1f} s** of wall time '
         f'(' + ', '.join(f'{k} {v:.1f} s' for k, v in summary['timings_s'].items()) + ').',
         '',
         '## Protocol',
         '',
         f'- Training: {summary["n_training_demos"]} demonstrations ({size.n_trajectories} '
         f'open-loop trajectories x {size.n_train_participants} participants x '
         f'{size.n_train_repetitions} repetitions, {size.duration_s:g} s each, 30 Hz); model: '
         f'{exp["model"].n_dof} DoFs (hand x/y/z observed, {sim.muscles.n} measured muscle '
         f'pressures controlled), state dimension {exp["model"].state_dim}.',
         f'- Test: {size.n_trained} training participants (T) + {size.n_new} new ones (NT), '
         f'{size.n_repetitions} repetition(s) each of BIP at fast/normal/slow/none and of 4 static '
         f'open-loop trajectories to new end points: **{n_test} test interactions**. In the '
         f'static scenarios the human follows the robot at {STATIC_SPEED} speed (the paper gives '
         'the speeds only for the BIP scenarios).',
         f'- Artificial pause: one normal-speed BIP interaction per participant with a '
         f'{size.pause_s:g} s pause before the reaction ({summary["n_pause_interactions"]} '
         'interactions, not counted above; same participants, end points and seeds as the '
         'first normal repetition).',
         (f'- Closed loop of the core path (`bip_ros.sim.closed_loop.BipPolicy`; in this run '
          f'bip_node, smoother and pam_driver do the same, next item): ' if gi else
          f'- Closed loop (`bip_ros.sim.closed_loop.BipPolicy`): ') + f'every 30 Hz hand sample into the '
         f'filter, a trajectory from the current phase to 1 re-planned at 3 Hz (0.1 s steps), '
         f'sampled and alpha-beta smoothed (alpha 0.5, beta 0.1) at 10 Hz, clamped to the muscle '
         f'limits, tracked by the 500 Hz PID and plant. Filter phase-acceleration noise '
         f'{summary["phase_accel_noise"]:g} 1/s^3.',
         *(_graph_markdown(gi) if gi else []),
         '',
         '## 1. Time-to-Completion (Table I)',
         '',
         f'TTC: start of the first {TTC_WINDOW_S:g} s window in which the variance of every DoF '
         f'is below its threshold, as a ratio of the trajectory length (lower is better), '
         f'counted from the first window in which something moves (read literally, the still '
         f'window before the human reacts would end every static interaction at 0). '
         f'**Interpretation of the thresholds:** the paper\'s "0.001 m for the human and 0.001 '
         f'MPa for the robot" are read as thresholds on the *variance* of each DoF in those units, '
         f'i.e. {TTC_THRESHOLD_M2:g} m^2 for each hand coordinate and {TTC_THRESHOLD_MPA2:g} MPa^2 '
         f'for each measured muscle pressure (std about 3.2 cm and 32 kPa). Robot DoFs are the '
         f'measured pressures interpolated onto the 30 Hz hand time base. Interactions that never '
         f'complete count as 1.0: {summary["ttc_incomplete"]} of them.',
         '',
         *_ttc_markdown(table),
         '',
         f'**bold ▼**: smallest mean in the column; _italic_ ≈: not significantly different from '
         f'it (two-sided Mann-Whitney U, p >= {SIGNIFICANCE}); variances are sample variances. '
         f'Rows BIP (x) pool the interactions at speed x; Static (k) is the k-th new end point. '
         f'Box plot: ![TTC](ttc.png)',
         '',
         '## 2. Phase and phase velocity at the period ends',
         '',
         'Periods from the simulated partner: before move = start to the reach onset, moving = '
         'onset to the planned end of the minimum-jerk reach, after move = to the end of the '
         'interaction. With no movement there are no periods; the normal speed\'s median period '
         'ends are used. The values are the filter state after the last hand sample at or before '
         'each period end.',
         '',
         *_phase_markdown(stats),
         '',
         '![phase and phase velocity per period, one interaction per speed](phase_periods.png)',
         '',
         '![distributions over all interactions; pause case](phase_distributions.png)',
         '',
         '## 3. Predicted pressure trajectories',
         '',
         f'Muscle {sim.muscles.names[traj_muscle]} (largest spread of the final BIP references '
         f'over the participants\' end points). Blue: the trajectory of the 17th inference step '
         f'(about 50 % of the interaction at 3 Hz), or of the first step at phase >= 0.5 when '
         f'that is earlier (here the phase is near 1 by the 17th step, 5.3 s); red: up to 15 '
         f'previous ones; gray: measured '
         f'pressure; orange: human hand x. Top: normal speed; middle: the fast interaction with '
         f'the nearest end point; bottom: the fast interaction with the most different end point.',
         '',
         '![predicted trajectory](predicted_trajectory.png)',
         '',
         '## 4. Correlations',
         '',
         f'Mean |Pearson r| between the 27 measured pressures and the hand x/y/z per interaction, '
         f'averaged over {corr["n_static"]} static and {corr["n_bip"]} BIP (fast/normal/slow) '
         f'interactions (|r| is averaged because the sign depends on the end point). The '
         f'histogram uses muscle **{corr["muscle_name"]}**: the static scenarios leave it '
         f'un-actuated in {corr["muscle_static_constant"]} of {corr["n_static_total"]} '
         f'interactions (those enter the static histogram) while training actuates it. '
         + (f'Muscles constant in every training trajectory: {", ".join(corr["never_trained"])}.'
            if corr['never_trained'] else
            'No muscle is constant in every training trajectory (each trajectory keeps 6 '
            'random muscles at rest), so the paper\'s "un-actuated" muscle is taken as '
            'un-actuated in the static scenarios, as in the paper\'s histogram.'),
         '',
         '![correlations](correlations.png)',
         '',
         '![sliding-window correlation histogram](correlation_histogram.png)',
         '',
         '## 5. Hand position and velocity',
         '',
         'Mean ± std over the BIP (fast/normal/slow) and static interactions; velocity from a '
         'Savitzky-Golay derivative (9 samples, order 2).',
         '',
         '![hand distributions](hand_distributions.png)',
         '',
         f'## 6. The paper\'s claims in simulation ({held} of {len(claims)} hold)',
         '',
         'Verdicts are computed from this run\'s data with the stated criteria.',
         '',
         '| # | claim | figure | verdict | evidence |',
         '|---|---|---|---|---|']
    for i, c in enumerate(claims, 1):
        esc = lambda x: x.replace('|', '\\|')  # noqa: E731 - keep the table's columns
        L.append(f'| {i} | {esc(c["claim"])} | {c["figure"]} | **{c["verdict"]}** | '
                 f'{esc(c["evidence"])} |')
    L += ['', '## Notes', '',
          '- Everything is simulated: partner (`sim.partner`), arm (`sim.robot`), valves and '
          'muscles (`sim.plant`), driver PID (`control.pid`). Numbers describe the simulation, '
          'not the paper\'s robot.',
          ('- BIP interactions ran through the ROS node graph (`--graph`, see above); the '
           'static ones on the core simulator.' if gi else
           '- BIP interactions ran on the core simulator (`sim.closed_loop.BipPolicy`); '
           '`--graph` runs them through the ROS node graph.'),
          '- Raw numbers: `report.json`.', '']
    return '\n'.join(L)
