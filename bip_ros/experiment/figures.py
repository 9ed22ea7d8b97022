"""The report's PNG figures (matplotlib, Agg backend), one function per figure, and
``draw_figures`` which writes them all."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from bip_ros.experiment.settings import (CORR_WINDOW, INFERENCE_STEP, MOVING, N_PREVIOUS,
                                         PAPER_REPLAN_HZ,
                                         PERIOD_COLOR, PERIOD_LABEL, PERIODS, SPEEDS)

__all__ = ['FIGURES', 'draw_figures', 'trajectory_muscle', 'fig_ttc', 'fig_phase_periods',
           'fig_phase_distributions', 'fig_predicted', 'fig_correlations', 'fig_histogram',
           'fig_hands', 'pick_trajectory_cases', 'inference_step']

#: file names, in the order the report shows them
FIGURES = ('ttc.png', 'phase_periods.png', 'phase_distributions.png', 'predicted_trajectory.png',
           'correlations.png', 'correlation_histogram.png', 'hand_distributions.png')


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
    """The step about 50 % through the interaction: the last one by the time of the paper's
    17th step (16 steps at its 3 Hz after the first, 5.3 s; the same step at any re-plan
    rate), or the first step at phase >= 0.5 when that comes earlier (in simulation the
    phase reaches ~1 by 5.3 s, and the trajectory would be a single point)."""
    if not steps:
        return 0
    t17 = steps[0].t + INFERENCE_STEP / PAPER_REPLAN_HZ + 1e-6
    paper = max(sum(1 for st in steps if st.t <= t17) - 1, 0)
    half = next((j for j, st in enumerate(steps) if st.phase >= 0.5), len(steps) - 1)
    return max(min(paper, half, len(steps) - 1), 0)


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



def trajectory_muscle(items) -> int:
    """Muscle of the trajectory figure: the widest pressure spread over the BIP end points."""
    bipm = [it for it in items if it.kind == 'bip' and it.speed in MOVING]
    ends_p = np.array([it.rec.reference[-1] for it in bipm]) if bipm else None
    return int(np.argmax(np.ptp(ends_p, axis=0))) if ends_p is not None else 0


def draw_figures(out: Path, items, table: dict, ends: dict, stats: dict, corr: dict,
                 hands: dict, muscle: int, muscle_names) -> list[Path]:
    """Write every figure of ``FIGURES`` into ``out``; their paths."""
    draw = {
        'ttc.png': lambda p: fig_ttc(p, table, items),
        'phase_periods.png': lambda p: fig_phase_periods(p, items, ends),
        'phase_distributions.png': lambda p: fig_phase_distributions(p, stats),
        'predicted_trajectory.png': lambda p: fig_predicted(p, items, muscle,
                                                            muscle_names[muscle]),
        'correlations.png': lambda p: fig_correlations(p, corr, muscle_names),
        'correlation_histogram.png': lambda p: fig_histogram(p, corr),
        'hand_distributions.png': lambda p: fig_hands(p, hands),
    }
    for name in FIGURES:
        draw[name](out / name)
    return [out / name for name in FIGURES]
