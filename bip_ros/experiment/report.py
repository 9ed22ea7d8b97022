"""``build_report``: run the experiment, analyse it, and write ``report.md``, ``report.json``
and the figures (the entry ``bip-ros report`` and the tests use)."""
from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from bip_ros.experiment.claims import ClaimInputs, ClaimResult, evaluate_claims
from bip_ros.experiment.correlations import correlation_data
from bip_ros.experiment.evidence import evidence
from bip_ros.experiment.fair import FairComparison, fair_comparison
from bip_ros.experiment.lag import lag_section
from bip_ros.experiment.figures import draw_figures, trajectory_muscle
from bip_ros.experiment.markdown import render_markdown
from bip_ros.experiment.run import Experiment, run_experiment
from bip_ros.experiment.settings import FULL, QUICK
from bip_ros.experiment.statistics import hand_profiles, period_ends, phase_stats, ttc_table

__all__ = ['Analysis', 'analyse', 'build_report', 'summary_dict', 'temporal_section_rows',
           'TEMPORAL_FIGURE']


@dataclass(frozen=True)
class Analysis:
    """Everything computed from one run's interactions."""

    table: dict                       # statistics.ttc_table
    ends: dict                        # statistics.period_ends
    stats: dict                       # statistics.phase_stats
    corr: dict                        # correlations.correlation_data
    hands: dict                       # statistics.hand_profiles
    claims: list[ClaimResult]
    trajectory_muscle: int
    fair: FairComparison | None = None   # the comparison without the built-in lead


def analyse(exp: Experiment) -> Analysis:
    """Table I, phase statistics, correlations, hand profiles and the claims of ``exp``."""
    items = exp.items
    table = ttc_table(items)
    ends = period_ends(items, exp.size.duration_s)
    stats = phase_stats(items, ends)
    corr = correlation_data(items, exp.demos, exp.sim)
    hands = hand_profiles(items)
    rest = np.asarray(exp.sim.muscles.rest_pa, float)
    claims = evaluate_claims(ClaimInputs(table, stats, items, corr, hands,
                                         exp.model.phase_velocity_mean, rest))
    fair = (fair_comparison(items, exp.lead_static, claims, exp.model.phase_velocity_mean, rest)
            if exp.lead_static else None)
    return Analysis(table, ends, stats, corr, hands, claims, trajectory_muscle(items), fair)


def _claim_dict(c: ClaimResult) -> dict:
    return {'key': c.key, 'claim': c.statement, 'figure': c.figure, 'verdict': c.verdict,
            'evidence': evidence(c), 'criterion': c.criterion, 'numbers': dict(c.numbers),
            'by_construction': c.by_construction}


def _fair_dict(f: FairComparison | None) -> dict | None:
    from bip_ros.experiment.fair import FAIR_DESIGN
    if f is None:
        return None
    return {'design': FAIR_DESIGN, 'n_static_interactions': f.n_static,
            'robot_reaches_threshold': f.robot_reaches_threshold,
            'ttc': {f'{r}|{c}': dict(cell) for (r, c), cell in f.table['cells'].items()},
            'claims': [{**_claim_dict(c), 'verdict_paper_protocol': o.verdict}
                       for c, o in zip(f.claims, f.original)]}


def summary_dict(exp: Experiment, a: Analysis, quick: bool, n_test: int,
                 elapsed: float) -> dict:
    """The content of ``report.json``."""
    items = exp.items
    return {
        'quick': quick, 'seed': exp.seed, 'protocol': asdict(exp.size),
        'n_test_interactions': n_test,
        'n_pause_interactions': sum(1 for it in items if it.kind == 'pause'),
        'n_training_demos': len(exp.demos), 'phase_accel_noise': exp.phase_accel_noise,
        'ttc': {f'{r}|{c}': dict(cell) for (r, c), cell in a.table['cells'].items()},
        'ttc_incomplete': int(sum(1 for it in items if it.ttc >= 1.0)),
        'phase': {g: {p: {k: np.asarray(v).tolist() for k, v in d.items()}
                      for p, d in per.items()} for g, per in a.stats.items()},
        'claims': [_claim_dict(c) for c in a.claims],
        'fair_comparison': _fair_dict(a.fair),
        'trajectory_muscle': exp.sim.muscles.names[a.trajectory_muscle],
        'histogram_muscle': a.corr['muscle_name'],
        'timings_s': exp.timings, 'elapsed_s': elapsed,
        'runner': 'graph' if exp.graph is not None else 'core',
        'graph': exp.graph,
    }


TEMPORAL_FIGURE = 'temporal.png'
"""The temporal sweep's figure (``bip_ros.experiment.temporal.plot_sweep``)."""


def temporal_section_rows(out: Path, exp: Experiment, quick: bool) -> list:
    """Run the temporal sweep (issue 11) on the report's model, draw ``temporal.png``."""
    from bip_ros.experiment.temporal import SweepConfig, plot_sweep, temporal_sweep
    rows = temporal_sweep(SweepConfig.for_report(quick, exp.seed), model=exp.model)
    plot_sweep(rows, out / TEMPORAL_FIGURE)
    return rows


def build_report(out: Path, quick: bool = False, seed: int = 0,
                 phase_accel_noise: float | None = None, log=None,
                 graph: dict | None = None, lag_features: bool | None = None,
                 recognition_model: Path | None = None) -> dict:
    """Run the experiment and write ``out/report.md`` + figures; returns paths and numbers.

    ``graph``: ``{'backend': 'sim'|'internal', 'limit': int|None}`` runs the BIP interactions
    through the node graph (see ``run.run_experiment``). ``recognition_model``: a library
    model file; adds the recognition section (``experiment.recognition``)."""
    t_start = time.perf_counter()
    out = Path(out)
    say = log or (lambda m: None)
    size = QUICK if quick else FULL
    say(f'bip-ros report ({"quick" if quick else "full"} protocol, seed {seed}'
        f'{", BIP through the node graph" if graph is not None else ""})')
    exp = run_experiment(size, seed, phase_accel_noise, log, graph=graph, out=out,
                         lag_features=lag_features)
    t1 = time.perf_counter()
    a = analyse(exp)
    exp.timings['analysis'] = time.perf_counter() - t1
    t1 = time.perf_counter()
    figures = draw_figures(out, exp.items, a.table, a.ends, a.stats, a.corr, a.hands,
                           a.trajectory_muscle, exp.sim.muscles.names)
    exp.timings['figures'] = time.perf_counter() - t1
    say(f'  analysis {exp.timings["analysis"]:.1f} s, figures {exp.timings["figures"]:.1f} s')
    t1 = time.perf_counter()
    sweep = temporal_section_rows(out, exp, quick)
    figures = [*figures, out / TEMPORAL_FIGURE]
    exp.timings['temporal'] = time.perf_counter() - t1
    say(f'  temporal sweep {len(sweep)} rows, {exp.timings["temporal"]:.1f} s')

    n_test = sum(1 for it in exp.items if it.kind in ('bip', 'static'))
    elapsed = time.perf_counter() - t_start
    summary = summary_dict(exp, a, quick, n_test, elapsed)
    summary['lag'] = lag_section(out, exp, lag_features)
    summary['temporal'] = [asdict(r) for r in sweep]
    if recognition_model is not None:
        from bip_ros.experiment.recognition import recognition_section
        summary['recognition'] = recognition_section(out, Path(recognition_model))
    (out / 'report.json').write_text(json.dumps(summary, indent=1, default=float))
    (out / 'report.md').write_text(render_markdown(summary, exp, a, n_test, elapsed, sweep))
    return {'report': out / 'report.md', 'figures': figures, 'elapsed_s': elapsed,
            'table': a.table, 'claims': a.claims, 'stats': a.stats, 'summary': summary}
