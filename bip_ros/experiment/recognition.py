"""The report's recognition section (issue 14): which interaction a new partner starts.

Given a library model (``bip-ros train --label ...``, several primitives), every interaction
of it is performed by new leading partners (held-out seed, three speeds;
:func:`bip_ros.sim.recognition_trials.held_out_trials`) in front of the recogniser at
bip_node's defaults. The section gives the accuracy against the fraction of the reach
observed (the curve and its figure), the share committed, the confusion matrix of the
commits and the time to commit. ``bench/recognition.py`` prints the same figures for other
thresholds and evidence.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ['FRACTIONS', 'recognition_section', 'recognition_markdown', 'plot_recognition']

FRACTIONS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)


def _recogniser(lib):
    """The recogniser bip_node builds, at its parameter defaults."""
    from bip_ros.core.reach import ReachConfig
    from bip_ros.core.recognition import RecognitionConfig, Recogniser
    from bip_ros.params import node_spec
    p = node_spec('bip_node').defaults()
    std = float(p['recognition_std_m'])
    return Recogniser(lib, config=RecognitionConfig(
        forgetting=float(p['recognition_forgetting']),
        commit_probability=float(p['commit_probability']),
        observation_std_m=std, reach=ReachConfig(observation_std_m=std)))


def recognition_section(out: Path, model_path: Path, seed: int = 100, n_partners: int = 10,
                        n_repetitions: int = 1) -> dict:
    """Run the held-out trials with the library at ``model_path``; write the figure into
    ``out``; return the numbers (JSON-ready)."""
    from bip_ros.core.library import PrimitiveLibrary
    from bip_ros.sim.recognition_trials import held_out_trials
    lib = PrimitiveLibrary.load(model_path)
    if len(lib) < 2:
        raise ValueError(f'{model_path}: the recognition section needs several primitives')
    rec = _recogniser(lib)
    ts = held_out_trials(rec, seed=seed, n_partners=n_partners, n_repetitions=n_repetitions)
    cf, cs = ts.commit_fractions(), ts.commit_seconds()
    sec = {
        'model': Path(model_path).name, 'names': list(ts.names), 'seed': seed,
        'n_trials': len(ts.trials), 'commit_probability': rec.config.commit_probability,
        'fractions': list(FRACTIONS), 'accuracy': ts.accuracy(FRACTIONS).tolist(),
        'committed': ts.committed_share(FRACTIONS).tolist(),
        'confusion': ts.confusion().tolist(), 'wrong_commits': ts.wrong_commits,
        'no_commit': 1.0 - cf.size / len(ts.trials),
        'commit_fraction_median': float(np.median(cf)) if cf.size else None,
        'commit_s_median': float(np.median(cs)) if cs.size else None,
        'commit_s_p90': float(np.percentile(cs, 90)) if cs.size else None,
    }
    sec['figure'] = plot_recognition(Path(out) / 'recognition.png', sec).name
    return sec


def plot_recognition(path: Path, sec: dict) -> Path:
    """Accuracy and share committed against the fraction of the reach observed."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 3.6))
    f = 100 * np.asarray(sec['fractions'])
    ax.plot(f, 100 * np.asarray(sec['accuracy']), 'o-', label='correct answer')
    ax.plot(f, 100 * np.asarray(sec['committed']), 's--', label='committed')
    ax.axhline(95, color='grey', lw=0.8, ls=':')
    ax.axvline(40, color='grey', lw=0.8, ls=':')
    ax.set_xlabel('reach observed (%)')
    ax.set_ylabel('trials (%)')
    ax.set_ylim(-2, 102)
    ax.set_title(f'Recognition of {len(sec["names"])} interactions, {sec["n_trials"]} new '
                 'partners')
    ax.legend(loc='lower right')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def recognition_markdown(sec: dict | None) -> list[str]:
    """The markdown of :func:`recognition_section`'s result (nothing without one)."""
    if not sec:
        return []
    pct = lambda v: f'{100 * v:.1f} %'   # noqa: E731
    lines = ['## Recognition of interactions (issue 14)', '',
             f'Library `{sec["model"]}` ({", ".join(sec["names"])}); {sec["n_trials"]} new '
             f'leading partners (seed {sec["seed"]}, three speeds), bip_node defaults '
             f'(commit at {sec["commit_probability"]:g}). The answer at a fraction of the '
             'reach is the committed primitive, else the most probable one.', '',
             '| reach observed | ' + ' | '.join(f'{100 * f:.0f} %' for f in sec['fractions'])
             + ' |', '|---' * (len(sec['fractions']) + 1) + '|',
             '| correct | ' + ' | '.join(pct(a) for a in sec['accuracy']) + ' |',
             '| committed | ' + ' | '.join(pct(c) for c in sec['committed']) + ' |', '',
             f'Wrong commits {pct(sec["wrong_commits"])}, no commit {pct(sec["no_commit"])}.']
    if sec['commit_s_median'] is not None:
        lines.append(f'Time to commit: median {sec["commit_fraction_median"]:.2f} of the reach, '
                     f'{sec["commit_s_median"]:.2f} s after the onset (p90 '
                     f'{sec["commit_s_p90"]:.2f} s).')
    names = sec['names']
    lines += ['', 'Confusion (rows: performed, columns: committed):', '',
              '| | ' + ' | '.join(names) + ' | none |', '|---' * (len(names) + 2) + '|']
    lines += [f'| {n} | ' + ' | '.join(str(v) for v in row) + ' |'
              for n, row in zip(names, sec['confusion'])]
    lines += ['', f'![recognition]({sec["figure"]})', '']
    return lines
