"""``report.md``: the report's text, written from the experiment and its typed results."""
from __future__ import annotations

import json

import numpy as np

from bip_ros.experiment.lag import lag_markdown
from bip_ros.experiment.recognition import recognition_markdown
from bip_ros.sim.closed_loop import DEFAULT_ALPHA, DEFAULT_BETA, DEFAULT_REPLAN_HZ
from bip_ros.experiment.claims import HOLDS
from bip_ros.experiment.evidence import evidence, fmt as _fmt
from bip_ros.experiment.settings import (PERIOD_LABEL, PERIODS, SIGNIFICANCE, SPEEDS,
                                         STATIC_SPEED, TTC_THRESHOLD_M2, TTC_THRESHOLD_MPA2,
                                         TTC_WINDOW_S)

__all__ = ['render_markdown']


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
    restarts = gi.get('restarts') or []
    again = (f' **Restarted {len(restarts)} time(s)** after pam_driver latched its e-stop '
             '(an operator releases it on the robot): '
             + '; '.join(f'interaction {r["interaction"]} ({r["label"]}), run again on a '
                         f'fresh graph: {r["faults"]}' for r in restarts)
             + '.' if restarts else '')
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
        f"bip_node's filter noise, {DEFAULT_REPLAN_HZ:g} Hz re-plans and 0.1 s steps match the "
        f'core path, while '
        f'the smoother node also rate-limits (`max_rate_fraction`). The static scenarios '
        f'are open loop (no BIP) and stay on the core simulator. Shutdown: '
        f'{"clean" if not bad else "exit codes " + json.dumps(bad)}; logs: `graph/logs`.'
        + again + lim]


def _command(summary: dict, gi: dict | None) -> str:
    """The command line that regenerates this report."""
    return 'bip-ros report --out DIR' + (' --quick' if summary['quick'] else '') + \
        (f' --seed {summary["seed"]}' if summary['seed'] else '') + \
        ((' --graph' + (f' --graph-backend {gi["backend"]}' if gi['backend'] != 'sim' else '')
          + (f' --graph-limit {gi["limit"]}' if gi['limit'] else '')) if gi else '')


def _header(summary: dict, gi: dict | None, elapsed: float) -> list[str]:
    return [f'# BIP handshake experiment in simulation{" (quick protocol)" if summary["quick"] else ""}',
            '',
            f'Regenerate with `{_command(summary, gi)}`; this run took **{elapsed:.1f} s** of '
            f'wall time ('
            + ', '.join(f'{k} {v:.1f} s' for k, v in summary['timings_s'].items()) + ').',
            '']


def _protocol(summary: dict, exp, n_test: int) -> list[str]:
    size, gi, muscles, model = exp.size, exp.graph, exp.sim.muscles, exp.model
    return [
        '## Protocol',
        '',
        f'- Training: {summary["n_training_demos"]} demonstrations ({size.n_trajectories} '
        f'open-loop trajectories x {size.n_train_participants} participants x '
        f'{size.n_train_repetitions} repetitions, {size.duration_s:g} s each, 30 Hz); model: '
        f'{model.n_dof} DoFs (hand x/y/z observed, {muscles.n} measured muscle '
        f'pressures controlled), state dimension {model.state_dim}.',
        f'- Test: {size.n_trained} training participants (T) + {size.n_new} new ones (NT), '
        f'{size.n_repetitions} repetition(s) each of BIP at fast/normal/slow/none and of 4 static '
        f'open-loop trajectories to new end points: **{n_test} test interactions**. In the '
        f'static scenarios the human follows the robot at {STATIC_SPEED} speed (the paper gives '
        'the speeds only for the BIP scenarios).',
        f'- Artificial pause: one normal-speed BIP interaction per participant with a '
        f'{size.pause_s:g} s pause before the reaction ({summary["n_pause_interactions"]} '
        'interactions, not counted above; same participants, end points and seeds as the '
        'first normal repetition).',
        ('- Closed loop of the core path (`bip_ros.sim.closed_loop.BipPolicy`; in this run '
         'bip_node, smoother and pam_driver do the same, next item): ' if gi else
         '- Closed loop (`bip_ros.sim.closed_loop.BipPolicy`): ') + 'every 30 Hz hand sample '
        'into the filter, a trajectory from the current phase to 1 re-planned at '
        f'{DEFAULT_REPLAN_HZ:g} Hz (bip_node\'s default; the paper: 3 Hz; 0.1 s '
        f'steps), sampled and alpha-beta smoothed (alpha {DEFAULT_ALPHA:g}, beta '
        f'{DEFAULT_BETA:g}; the paper: 0.5, 0.1) at 10 Hz, clamped to the '
        'muscle limits, tracked by the 500 Hz PID and plant. Filter phase-acceleration noise '
        f'{summary["phase_accel_noise"]:g} 1/s^3.',
        *(_graph_markdown(gi) if gi else []),
        '']


def _ttc_section(summary: dict, table: dict) -> list[str]:
    return [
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
        '']


def _phase_section(stats: dict) -> list[str]:
    return [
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
        '']


def _trajectory_section(muscle_name: str) -> list[str]:
    return [
        '## 3. Predicted pressure trajectories',
        '',
        f'Muscle {muscle_name} (largest spread of the final BIP references '
        f'over the participants\' end points). Blue: the trajectory of the inference step at '
        f'the time of the paper\'s 17th (5.3 s at its 3 Hz; about 50 % of the interaction), or '
        f'of the first step at phase >= 0.5 when that is earlier (here the phase is near 1 by '
        f'5.3 s); red: up to 15 '
        f'previous ones; gray: measured '
        f'pressure; orange: human hand x. Top: normal speed; middle: the fast interaction with '
        f'the nearest end point; bottom: the fast interaction with the most different end point.',
        '',
        '![predicted trajectory](predicted_trajectory.png)',
        '']


def _correlation_section(corr: dict) -> list[str]:
    return [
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
        '']


def _hand_section() -> list[str]:
    return [
        '## 5. Hand position and velocity',
        '',
        'Mean ± std over the BIP (fast/normal/slow) and static interactions; velocity from a '
        'Savitzky-Golay derivative (9 samples, order 2).',
        '',
        '![hand distributions](hand_distributions.png)',
        '']


def _esc(x: str) -> str:
    """``x`` with its pipes escaped, to keep a table's columns."""
    return x.replace('|', '\\|')


def _claims_section(claims) -> list[str]:
    held = sum(c.verdict == HOLDS for c in claims)
    built = sum(bool(c.by_construction) for c in claims)
    lines = [f'## 6. The paper\'s claims in simulation ({held} of {len(claims)} hold)',
             '',
             'Verdicts are computed from this run\'s data with the stated criteria; TTC verdicts '
             f'need the one-sided Mann-Whitney test they print to give p < {SIGNIFICANCE}. '
             f'**Built in by the simulation** marks the {built} claims whose verdict the '
             'simulated protocol produces in whole or in part, whatever BIP does; section 6a '
             'removes the built-in lead and judges claims 5-8 again.',
             '',
             '| # | claim | figure | verdict | evidence | built in by the simulation |',
             '|---|---|---|---|---|---|']
    for i, c in enumerate(claims, 1):
        lines.append(f'| {i} | {_esc(c.statement)} | {c.figure} | **{c.verdict}** | '
                     f'{_esc(evidence(c))} | {_esc(c.by_construction) or "no"} |')
    return lines


def _fair_section(fair, claims) -> list[str]:
    """Section 6a: claims 5-8 without the lead the simulated protocol builds in."""
    if fair is None:
        return []
    from bip_ros.experiment.fair import FAIR_DESIGN
    number = {c.key: i for i, c in enumerate(claims, 1)}
    lines = ['', '### 6a. Without the built-in lead (fair comparison)', '',
             'In the protocol above the BIP partners lead while the static partners follow a '
             'robot ramp that starts at 1 s, so the static human starts later whatever either '
             f'robot does. Here: {FAIR_DESIGN} ({fair.n_static} static interactions). '
             'Measured pressures reaching the TTC robot threshold in some window: '
             + ', '.join(f'{k} {_fmt(v * 100, 0)} %' for k, v in
                         fair.robot_reaches_threshold.items())
             + ' of the interactions. Table I again, with these rows:', '',
             *_ttc_markdown(fair.table), '',
             '| # | claim | verdict, paper protocol | verdict, fair comparison | evidence '
             '(fair) | still built in |',
             '|---|---|---|---|---|---|']
    for c, o in zip(fair.claims, fair.original):
        lines.append(f'| {number[c.key]} | {_esc(c.statement)} | {o.verdict} | **{c.verdict}** | '
                     f'{_esc(evidence(c))} | {_esc(c.by_construction) or "no"} |')
    return lines


def _temporal_section(rows) -> list[str]:
    """Section 7: the temporal sweep (speeds, pauses, a still partner; issue 11)."""
    if not rows:
        return []
    from bip_ros.experiment.temporal import sweep_table
    methods = sorted({r.method for r in rows})
    return ['', '## 7. Following a partner in time (temporal sweep)', '',
            'New simulated partners replay time-warped demonstrations (`bench/temporal.py`, '
            '`bip_ros.experiment.temporal`): speed factors, pauses before and in the middle of '
            'the reach, and a partner who never moves. End-phase error (target <= 0.05), RMSE '
            '(Pa) of the predicted pressures at 25/50/75/100 % (the roll-out on the sample '
            'grid) against the known-phase oracle, the lowest phase velocity during a pause over '
            "the prior's (target < 0.1) and the still partner's reference travel over a normal "
            f'handshake\'s (target < 5 %). Methods: {", ".join(methods)}.', '',
            sweep_table(rows), '',
            '![temporal sweep](temporal.png)', '']


def _notes(gi: dict | None) -> list[str]:
    return ['', '## Notes', '',
            '- Everything is simulated: partner (`sim.partner`), arm (`sim.robot`), valves and '
            'muscles (`sim.plant`), driver PID (`control.pid`). Numbers describe the simulation, '
            'not the paper\'s robot.',
            ('- BIP interactions ran through the ROS node graph (`--graph`, see above); the '
             'static ones on the core simulator.' if gi else
             '- BIP interactions ran on the core simulator (`sim.closed_loop.BipPolicy`); '
             '`--graph` runs them through the ROS node graph.'),
            '- Raw numbers: `report.json`.', '']


def render_markdown(summary: dict, exp, analysis, n_test: int, elapsed: float,
                    temporal=()) -> str:
    """The whole ``report.md`` of one run (``exp``: ``run.Experiment``; ``analysis``:
    ``report.Analysis``; ``temporal``: the sweep's ``TemporalRow`` s)."""
    a = analysis
    lines = [*_header(summary, exp.graph, elapsed),
             *_protocol(summary, exp, n_test),
             *_ttc_section(summary, a.table),
             *_phase_section(a.stats),
             *_trajectory_section(exp.sim.muscles.names[a.trajectory_muscle]),
             *_correlation_section(a.corr),
             *_hand_section(),
             *_claims_section(a.claims),
             *_fair_section(getattr(a, 'fair', None), a.claims),
             *_optional_sections(summary, temporal),
             *_notes(exp.graph)]
    return '\n'.join(lines)


def _optional_sections(summary: dict, temporal) -> list[str]:
    """The optional sections after the claims, in report order: one row per section, its
    writer and its data; a writer returns [] when its section has no data (not run)."""
    sections = ((lag_markdown, summary.get('lag')),
                (_temporal_section, list(temporal)),
                (recognition_markdown, summary.get('recognition')))
    return [line for write, data in sections for line in write(data)]
