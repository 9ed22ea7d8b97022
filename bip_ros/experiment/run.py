"""Run the simulated experiment: train the model, run the static and the BIP / pause test
interactions (on the core simulator, or the BIP ones through the node graph), and collect
them as ``Interaction`` objects with their Time-to-Completion."""
from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from bip_ros.experiment.interactions import Interaction, recording_array
from bip_ros.experiment.settings import RATE_HZ, SPEEDS, STATIC_SPEED, ProtocolSize
from bip_ros.experiment.statistics import ttc

__all__ = ['Experiment', 'BipRun', 'run_experiment', 'training_demos', 'train_model', 'run_static',
           'run_static_leading', 'static_interactions', 'bip_scenarios', 'run_bip_core',
           'run_bip_through_graph', 'collect_interactions', 'core_policy_config']


@dataclass
class Experiment:
    """Everything one run produced."""

    size: ProtocolSize
    seed: int
    sim: object                       # protocol.Simulator
    model: object                     # BipModel
    demos: list                       # training Recordings
    items: list[Interaction]
    timings: dict[str, float]         # stage -> seconds, in run order
    phase_accel_noise: float
    graph: dict | None                # graph facts when the BIP part ran through the graph
    #: the static trajectories with leading partners (``fair``), not the paper's protocol
    lead_static: list[Interaction] = field(default_factory=list)


@dataclass
class BipRun:
    """The BIP / pause interactions of one run."""

    recs: list
    histories: list
    graph: dict | None = None


@contextmanager
def _timed(timings: dict, key: str):
    t = time.perf_counter()
    yield
    timings[key] = time.perf_counter() - t


def training_demos(size: ProtocolSize, seed: int, sim) -> list:
    """The simulated training demonstrations (open-loop robot, the human follows)."""
    from bip_ros.sim.protocol import training_set
    return training_set(seed=seed, n_trajectories=size.n_trajectories,
                        n_participants=size.n_train_participants,
                        n_repetitions=size.n_train_repetitions, duration_s=size.duration_s,
                        sim=sim)


def train_model(demos: list, seed: int, sim):
    """The ``BipModel`` of ``demos``: hand x/y/z observed, the measured pressures controlled."""
    from bip_ros.core.tuning import train_tuned
    names = ['hand_x', 'hand_y', 'hand_z', *sim.muscles.names]
    model = train_tuned([recording_array(d) for d in demos], slice(0, 3),
                        participants=[d.info.get('participant') for d in demos], dof_names=names,
                           units=['m'] * 3 + ['Pa'] * sim.muscles.n, sample_rate_hz=RATE_HZ,
                           info={'source': 'bip-ros report', 'seed': seed})
    return model


def run_static(size: ProtocolSize, seed: int, sim) -> list:
    """The static open-loop test interactions (4 new end points, the human follows)."""
    from bip_ros.sim.protocol import static_test_set
    return static_test_set(seed=seed, n_trained=size.n_trained, n_new=size.n_new,
                           speeds=(STATIC_SPEED,) * 4, n_repetitions=size.n_repetitions,
                           duration_s=size.duration_s, sim=sim)


def run_static_leading(size: ProtocolSize, seed: int, sim) -> list:
    """The static trajectories with the BIP partners at the static speed, leading
    (``sim.protocol.static_lead_test_set``; the fair comparison of ``experiment.fair``)."""
    from bip_ros.sim.protocol import static_lead_test_set
    return static_lead_test_set(seed=seed, n_trained=size.n_trained, n_new=size.n_new,
                                speed=STATIC_SPEED, n_repetitions=size.n_repetitions,
                                duration_s=size.duration_s, sim=sim)


def static_interactions(static: list) -> list[Interaction]:
    """One ``Interaction`` (kind 'static', row 'Static (k)') per static recording."""
    items = []
    for rec in static:
        k = int(rec.info['trajectory_id'][1:])
        items.append(Interaction('static', f'Static ({k})', rec.info['speed'],
                                 rec.info['participant'],
                                 rec.info['trained_participant'] == 'true', rec))
    return items


def bip_scenarios(size: ProtocolSize, seed: int) -> tuple[list, list]:
    """``(BIP (partner, info) pairs at every speed, pause pairs)``."""
    from bip_ros.sim.protocol import bip_test_partners
    bip = bip_test_partners(seed=seed, n_trained=size.n_trained, n_new=size.n_new,
                            speeds=SPEEDS, n_repetitions=size.n_repetitions)
    pause = bip_test_partners(seed=seed, n_trained=size.n_trained, n_new=size.n_new,
                              speeds=('normal',), n_repetitions=1, pause_s=size.pause_s)
    return bip, pause


def core_policy_config(q: float, lag_features: bool | None = None,
                       filter_overrides: dict | None = None):
    """The core path's ``BipPolicyConfig``: phase noise ``q``, rollouts capped at 300 points
    (``graph_runner.bip_node_params`` gives bip_node the same); ``lag_features`` switches lag
    compensation + feasibility (None: the graph's defaults); ``filter_overrides``: other
    ``FilterConfig`` fields (benchmarks of a filter setting, e.g. ``bench/velocity_spread.py``)."""
    from bip_ros.core.filter_config import FilterConfig
    from bip_ros.sim.closed_loop import BipPolicyConfig
    feat = {} if lag_features is None else {'compensate_lag': lag_features,
                                            'feasible': lag_features}
    fields = {'phase_accel_noise': q, 'max_rollout_samples': 300, **(filter_overrides or {})}
    return BipPolicyConfig(filter=FilterConfig(**fields), **feat)


def run_bip_core(model, sim, partners: list, infos: list, duration_s: float, q: float,
                 seed: int, lag_features: bool | None = None,
                 filter_overrides: dict | None = None) -> BipRun:
    """The BIP interactions on the core simulator (``sim.closed_loop.BipPolicy``);
    ``lag_features`` switches lag compensation + feasibility (None: the graph's defaults),
    ``filter_overrides``: :func:`core_policy_config`'s."""
    from bip_ros.sim.closed_loop import BipPolicy
    from bip_ros.sim.protocol import run_interactions
    policies = [BipPolicy(model, sim.muscles,
                          core_policy_config(q, lag_features, filter_overrides))
                for _ in partners]
    recs = run_interactions(partners, policies, duration_s, sim=sim, seed=seed + 2, infos=infos)
    return BipRun(recs, [pol.history for pol in policies])


def run_bip_through_graph(model, sim, partners: list, infos: list, duration_s: float, q: float,
                          seed: int, backend: str, out: Path, log=None) -> BipRun:
    """The BIP interactions through one running node graph (``graph_runner``)."""
    from bip_ros.experiment.graph_runner import GraphReportOptions, run_bip_graph
    gdir = out / 'graph'
    gdir.mkdir(parents=True, exist_ok=True)
    model_path = model.save(gdir / 'model.npz')
    res = run_bip_graph(model_path, partners, infos, duration_s, q, sim.muscles, gdir / 'logs',
                        seed=seed, options=GraphReportOptions(backend=backend), log=log)
    return BipRun(res['recs'], res['histories'], {**res['info'], 'stats': res['stats']})


def collect_interactions(static: list, bip: BipRun, partners: list,
                         n_bip: int) -> list[Interaction]:
    """Static then BIP then pause ``Interaction``s (the first ``n_bip`` of ``bip`` are BIP)."""
    items: list[Interaction] = static_interactions(static)
    for j, (rec, partner, hist) in enumerate(zip(bip.recs, partners, bip.histories)):
        kind = 'pause' if j >= n_bip else 'bip'
        speed = rec.info['speed']
        items.append(Interaction(kind, f'BIP ({speed})' if kind == 'bip' else 'BIP (pause)',
                                 speed, rec.info['participant'],
                                 rec.info['trained_participant'] == 'true', rec,
                                 history=hist, onset=partner.onset_time,
                                 end=partner.end_time,
                                 goal=None if partner.goal is None else partner.goal.copy()))
    return items


def run_experiment(size: ProtocolSize, seed: int, phase_accel_noise: float | None,
                   log=None, graph: dict | None = None, out: Path | None = None,
                   lag_features: bool | None = None,
                   filter_overrides: dict | None = None) -> Experiment:
    """Train, run the static and BIP tests; ``graph`` (``{'backend', 'limit'}``) runs the BIP
    and pause interactions through the node graph, ``limit`` keeping only the first ones
    (bip then pause order); ``filter_overrides``: ``FilterConfig`` fields of the core path's
    filter (:func:`core_policy_config`; not with ``graph``, whose bip_node takes parameters)."""
    if filter_overrides and graph is not None:
        raise ValueError('filter_overrides apply to the core path only (graph: bip_node '
                         'parameters)')
    from bip_ros.sim.closed_loop import DEFAULT_PHASE_ACCEL_NOISE
    from bip_ros.sim.protocol import Simulator

    say = log or (lambda m: None)
    timings: dict[str, float] = {}
    with _timed(timings, 'training set'):
        sim = Simulator.load(seed)
        demos = training_demos(size, seed, sim)
    say(f'  {len(demos)} training demonstrations ({timings["training set"]:.1f} s)')
    with _timed(timings, 'training'):
        model = train_model(demos, seed, sim)
    say(f'  model: {model.n_demos} demos, state dimension {model.state_dim} '
        f'({timings["training"]:.1f} s)')
    with _timed(timings, 'static tests'):
        static = run_static(size, seed, sim)
    say(f'  {len(static)} static interactions ({timings["static tests"]:.1f} s)')
    with _timed(timings, 'static tests, leading partners'):
        lead_static = static_interactions(run_static_leading(size, seed, sim))
    say(f'  {len(lead_static)} static interactions with leading partners (fair comparison, '
        f'{timings["static tests, leading partners"]:.1f} s)')

    from bip_ros.core.filter_config import resolve_phase_accel_noise
    q = resolve_phase_accel_noise(model, DEFAULT_PHASE_ACCEL_NOISE if phase_accel_noise is None
                                  else phase_accel_noise)
    bip, pause = bip_scenarios(size, seed)
    pairs = bip + pause
    if graph is not None and graph.get('limit'):
        pairs = pairs[:int(graph['limit'])]
    partners, infos = [p for p, _ in pairs], [dict(i) for _, i in pairs]
    n_bip = min(len(bip), len(pairs))
    key = 'BIP tests' if graph is None else 'BIP tests (graph)'
    with _timed(timings, key):
        if graph is None:
            run = run_bip_core(model, sim, partners, infos, size.duration_s, q, seed,
                               lag_features, filter_overrides)
        else:
            say(f'  {n_bip} BIP + {len(pairs) - n_bip} pause interactions through the node '
                f'graph (~12 s each)')
            run = run_bip_through_graph(model, sim, partners, infos, size.duration_s, q, seed,
                                        graph.get('backend', 'sim'),
                                        Path(out if out is not None else '.'), log)
            run.graph.update(limit=graph.get('limit'), n_scenarios=len(bip) + len(pause))
    say(f'  {n_bip} BIP + {len(pairs) - n_bip} pause interactions ({timings[key]:.1f} s)')
    with _timed(timings, 'TTC'):
        items = collect_interactions(static, run, partners, n_bip)
        for it in items + lead_static:
            it.ttc = ttc(it.rec)
    return Experiment(size, seed, sim, model, demos, items, timings, q, run.graph, lead_static)
