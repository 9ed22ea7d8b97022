"""Survivors report of a mutmut run (``make mutation``): score per module, every survivor.

Reads the ``*.meta`` files mutmut leaves in its mutants directory, groups the mutants into the
modules the mutation target covers, marks the survivors that docs/MUTATION.md lists as
equivalent (a line ``- `MUTANT_NAME`: reason``), and writes the report (score per module, then
each survivor with its diff from ``mutmut show``). Exit status 1 when a survivor is neither
killed nor listed as equivalent, or a module scores below the target.

Usage: python test/mutation_report.py MUTANTS_DIR REPORT_FILE [--no-diff]
"""
from __future__ import annotations

import argparse
import fnmatch
import json
import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

TARGET = 0.90
EQUIVALENTS_FILE = Path('docs/MUTATION.md')

ORACLE = ['bip_ros.core.evaluation.*KnownPhaseOracle*',
          'bip_ros.core.evaluation.x_true_phase_linear__mutmut_*',
          'bip_ros.core.evaluation.x_oracle_sequence__mutmut_*']
STILLNESS = ['bip_ros.core.stillness.*RestRegions*', 'bip_ros.core.stillness.*StillnessTest*',
             'bip_ros.core.stillness.*HeldSamples*',
             *(f'bip_ros.core.stillness.x_{f}__mutmut_*' for f in (
                 'rest_regions', 'replay_onset', 'arrive', 'stillness_threshold',
                 'arrival_threshold', 'observation_scatter', 'final_spread',
                 'prior_observed_mean'))]
PAUSE = ['bip_ros.core.pause.*PauseWatch*', 'bip_ros.core.pause.x_turning_points__mutmut_*']
TEMPO = ['bip_ros.core.tempo.*OnsetTempo*', 'bip_ros.core.tempo.x_tempo_levels__mutmut_*',
         'bip_ros.core.tempo.x_tempo_step__mutmut_*', 'bip_ros.core.tempo.x__d2__mutmut_*']

# (module label, meta file under the mutants dir, fnmatch patterns of the mutant names counted).
MODULES = [
    ('filter (core/filter.py)', 'bip_ros/core/filter.py.meta', ['bip_ros.core.filter.*']),
    ('filter config (core/filter_config.py)', 'bip_ros/core/filter_config.py.meta',
     ['bip_ros.core.filter_config.*']),
    ('filter roll-out (core/rollout.py)', 'bip_ros/core/rollout.py.meta',
     ['bip_ros.core.rollout.*']),
    ('model validation (core/model.py validate, load, from_parts, read_header, read_npz)',
     'bip_ros/core/model.py.meta',
     ['bip_ros.core.model.*validate__mutmut_*', 'bip_ros.core.model.*load__mutmut_*',
      'bip_ros.core.model.*from_parts__mutmut_*', 'bip_ros.core.model.x_read_header__mutmut_*',
      'bip_ros.core.model.x_read_npz__mutmut_*']),
    ('limiter (control/limits.py)', 'bip_ros/control/limits.py.meta', ['bip_ros.control.limits.*']),
    ('watchdog (control/watchdog.py)', 'bip_ros/control/watchdog.py.meta',
     ['bip_ros.control.watchdog.*']),
    ('bag reader (io/bags/read.py)', 'bip_ros/io/bags/read.py.meta', ['bip_ros.io.bags.read.*']),
    ('noise tuning (core/tuning.py)', 'bip_ros/core/tuning.py.meta', ['bip_ros.core.tuning.*']),
    ('known-phase oracle (core/evaluation.py KnownPhaseOracle, true_phase_linear, '
     'oracle_sequence)', 'bip_ros/core/evaluation.py.meta', ORACLE),
    ('still-hand rules (core/stillness.py)', 'bip_ros/core/stillness.py.meta', STILLNESS),
    ('pause rule (core/pause.py PauseWatch, turning_points)', 'bip_ros/core/pause.py.meta',
     PAUSE),
    ('onset tempo (core/tempo.py OnsetTempo, tempo_levels, tempo_step, _d2)',
     'bip_ros/core/tempo.py.meta', TEMPO),
    ('temporal rules around an update (core/rules.py)', 'bip_ros/core/rules.py.meta',
     ['bip_ros.core.rules.*']),
]

# mutmut's exit-code meaning (mutmut/stats.py); anything else is "suspicious".
STATUS = {1: 'killed', 3: 'killed', 0: 'survived', 5: 'no tests', 33: 'no tests', 34: 'skipped',
          36: 'timeout', 24: 'timeout', -24: 'timeout', 152: 'timeout', 255: 'timeout',
          37: 'caught by type check', None: 'not checked'}
KILLED = {'killed', 'timeout', 'caught by type check'}


def equivalents(path: Path = EQUIVALENTS_FILE) -> dict[str, str]:
    """Mutant name -> reason, from the ``- `name`: reason`` lines of docs/MUTATION.md."""
    if not path.is_file():
        return {}
    out = {}
    for line in path.read_text(encoding='utf-8').splitlines():
        m = re.match(r'\s*-\s+`([^`]+__mutmut_\d+)`\s*:\s*(.*)', line)
        if m:
            out[m.group(1)] = m.group(2).strip()
    return out


def load_results(mutants_dir: Path) -> list[tuple[str, list[tuple[str, str]]]]:
    """``[(module label, [(mutant name, status), ...]), ...]`` for the modules above."""
    out = []
    for label, meta, patterns in MODULES:
        path = mutants_dir / meta
        codes = json.loads(path.read_text())['exit_code_by_key'] if path.is_file() else {}
        rows = [(name, STATUS.get(code, 'suspicious')) for name, code in sorted(codes.items())
                if any(fnmatch.fnmatch(name, p) for p in patterns)]
        out.append((label, rows))
    return out


def show(name: str, source: Path) -> str:
    """The mutant's diff, as ``mutmut show`` prints it (in-process when mutmut allows)."""
    try:
        from mutmut.mutation.diff_apply import get_diff_for_mutant
        return get_diff_for_mutant(name, path=source).rstrip()
    except Exception:  # noqa: BLE001 - another mutmut version: ask its command line
        done = subprocess.run([sys.executable, '-m', 'mutmut', 'show', name], capture_output=True,
                              text=True, check=False)
        return (done.stdout or done.stderr).rstrip()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('mutants_dir', type=Path)
    ap.add_argument('report', type=Path)
    ap.add_argument('--no-diff', action='store_true', help='list survivors without their diffs')
    args = ap.parse_args(argv)
    eq = equivalents()
    meta_of = {label: meta for label, meta, _ in MODULES}
    results = load_results(args.mutants_dir)
    lines = [f'mutation score per module (target >= {TARGET:.0%} killed; equivalent mutants '
             f'listed in {EQUIVALENTS_FILE} are left out of the denominator)', '']
    ok = True
    survivors = []
    for label, rows in results:
        counts = Counter(status for _, status in rows)
        killed = sum(counts[s] for s in KILLED)
        equiv = [n for n, s in rows if s not in KILLED and n in eq]
        open_ = [(n, s) for n, s in rows if s not in KILLED and n not in eq]
        total = len(rows)
        raw = killed / total if total else 0.0
        net = killed / (total - len(equiv)) if total - len(equiv) else 1.0
        ok &= bool(total) and net >= TARGET and not open_
        detail = ', '.join(f'{s} {c}' for s, c in sorted(counts.items()))
        lines.append(f'{label}: {killed}/{total} killed = {raw:.1%}; {len(equiv)} equivalent; '
                     f'score {net:.1%}; {len(open_)} unexplained ({detail})')
        source = meta_of[label].removesuffix('.meta')
        survivors += [(label, n, s, eq.get(n), source) for n, s in rows if s not in KILLED]
    lines += ['', f'survivors ({len(survivors)}):']
    for label, name, status, reason, source in survivors:
        lines += ['', f'== {name}  [{status}]  ' + (f'EQUIVALENT: {reason}' if reason else
                                                   'UNEXPLAINED')]
        if not args.no_diff:
            lines.append(show(name, Path(source)))
    args.report.parent.mkdir(parents=True, exist_ok=True)
    args.report.write_text('\n'.join(lines) + '\n', encoding='utf-8')
    print('\n'.join(lines[:2 + len(results)]))
    verdict = 'all explained' if ok else 'UNEXPLAINED SURVIVORS or score below target'
    print(f'report: {args.report} ({verdict})')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
