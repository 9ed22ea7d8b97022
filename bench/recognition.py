#!/usr/bin/env python3
"""Recognition of primitives on new simulated partners, and its cost per observation.

For a library model (``bip-ros train --label ...``), every interaction is performed by new
participants (held-out seed, never trained on) at three speeds, through bip_node's start rules
(``bip_ros.sim.recognition_trials``); with ``--follow`` also new participants in the
demonstrations' own protocol (they follow an open-loop robot). Prints, per forgetting factor
of ``--forgetting``:
accuracy against the fraction of the reach observed (the curve), wrong commits, the share
committed and the time to commit at each commit probability of ``--commit`` (one run per factor,
every threshold read off its probabilities); then the confusion matrix of the first pair
and the mean / p50 / p99 cost (ms) of one observation through the recogniser before a commit
(every primitive's filter) and of the committed filter's update + roll-out.

    python bench/recognition.py MODEL [--partners 10] [--seed 100] [--forgetting 0.9,1.0]
                                      [--commit 0.99,0.9999] [--stable 1,3]

``--stable`` gives the commit rule's ``stable_samples`` (``core.recognition.commit_index``:
the same primitive over the threshold on that many observations in a row), each read off the
same probabilities as the thresholds.

Timings on shared VMs vary with CPU steal: compare the figures of one run as ratios.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

FRACTIONS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0)


def _curve(ts, label: str) -> None:
    import numpy as np
    acc = ts.accuracy(FRACTIONS)
    com = ts.committed_share(FRACTIONS)
    cf, cs = ts.commit_fractions(), ts.commit_seconds()
    print(f'\n## {label}: {len(ts.trials)} trials')
    print('fraction of reach ' + ' '.join(f'{f:>6.1f}' for f in FRACTIONS))
    print('correct answer %  ' + ' '.join(f'{100 * a:>6.1f}' for a in acc))
    print('committed %       ' + ' '.join(f'{100 * c:>6.1f}' for c in com))
    print(f'wrong commits {100 * ts.wrong_commits:.2f} %, no commit '
          f'{100 * (1 - cf.size / len(ts.trials)):.2f} %')
    if cf.size:
        print(f'time to commit: fraction of reach median {np.median(cf):.2f} '
              f'(p90 {np.percentile(cf, 90):.2f}, max {cf.max():.2f}); '
              f'after onset median {np.median(cs):.2f} s (p90 {np.percentile(cs, 90):.2f} s)')


def _cost(lib, calls: int) -> None:
    import numpy as np
    from bip_ros.core.recognition import RecognitionConfig, Recogniser
    rec = Recogniser(lib, config=RecognitionConfig(min_observations=10**9))
    m = lib.first
    traj = m.mean_trajectory(300)[:, m.observed_idx]
    ms, roll = [], []
    for k in range(calls):
        if k % 300 == 0:
            rec.reset()
        t0 = time.perf_counter()
        rec.assimilate(traj[k % 300], 1 / 30)
        ms.append((time.perf_counter() - t0) * 1e3)
    f = rec.filters[0]
    f.reset()
    for k in range(calls):
        if k % 300 == 0:
            f.reset()
        t0 = time.perf_counter()
        f.assimilate(traj[k % 300], 1 / 30)
        f.rollout(time_step=0.1)
        roll.append((time.perf_counter() - t0) * 1e3)
    print(f'\n## cost per observation ({calls} calls)        mean      p50      p99 (ms)')
    for label, v in ((f'recogniser, {len(lib)} filters', np.array(ms)),
                     ('committed: 1 update + roll-out', np.array(roll))):
        print(f'{label:<40} {v.mean():8.3f} {np.percentile(v, 50):8.3f} '
              f'{np.percentile(v, 99):8.3f}')


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('model', help='library model file (npz)')
    ap.add_argument('--partners', type=int, default=10, help='new participants')
    ap.add_argument('--repetitions', type=int, default=2, help='repetitions per speed')
    ap.add_argument('--seed', type=int, default=100, help='seed of the new participants')
    ap.add_argument('--forgetting', default='1.0,0.9',
                    help='forgetting factors (comma separated; the first is the reported one)')
    ap.add_argument('--evidence', default='reach', choices=('reach', 'filter'),
                    help='what the primitive probabilities weigh (core.recognition)')
    ap.add_argument('--commit', default='0.999,0.99,0.9999,0.999999',
                    help='commit probabilities (comma separated; the first is reported)')
    ap.add_argument('--stable', default='1',
                    help='stable_samples of the commit rule (comma separated; the first is '
                         'reported)')
    ap.add_argument('--min-observations', type=int, default=5,
                    help='observations before a commit')
    ap.add_argument('--follow', action='store_true',
                    help="also new partners following the robot (the demonstrations' protocol)")
    ap.add_argument('--calls', type=int, default=3000, help='timed observations')
    ap.add_argument('--threads', type=int, default=1, help='BLAS threads (one core: 1)')
    args = ap.parse_args()
    for var in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS'):
        os.environ[var] = str(args.threads)
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    import numpy as np
    from bip_ros.core.library import PrimitiveLibrary
    from bip_ros.core.recognition import RecognitionConfig, Recogniser
    from bip_ros.sim.recognition_trials import held_out_follow_trials, held_out_trials

    lib = PrimitiveLibrary.load(args.model)
    print(f'# {args.model}: primitives {", ".join(lib.names)}; {args.partners} new partners '
          f'(seed {args.seed}) x 3 speeds x {args.repetitions}; evidence {args.evidence}')
    first = None
    commits = [float(v) for v in args.commit.split(',') if v]
    stables = [int(v) for v in args.stable.split(',') if v]
    for lam in [float(v) for v in args.forgetting.split(',') if v]:
        # run without commits, then read every threshold off the same probabilities
        rec = Recogniser(lib, config=RecognitionConfig(forgetting=lam, evidence=args.evidence,
                                                       min_observations=10**9))
        raw = held_out_trials(rec, seed=args.seed, n_partners=args.partners,
                              n_repetitions=args.repetitions)
        sets = [('leading partners', raw)]
        if args.follow:
            sets.append(('following partners',
                         held_out_follow_trials(rec, seed=args.seed, n_partners=args.partners)))
        for label, trials in sets:
            for c, k in ((c, k) for c in commits for k in stables):
                ts = trials.recommitted(c, args.min_observations, k)
                _curve(ts, f'{label}, forgetting {lam:g}, commit at {c:g}'
                           + (f' held {k} samples' if k > 1 else ''))
                first = first or (lam, c, k, ts)
    lam, c, k, ts = first
    print(f'\n## confusion (forgetting {lam:g}, commit at {c:g}, held {k}): rows truth, '
          'columns committed')
    print(f'{"":>12} ' + ' '.join(f'{n:>10}' for n in ts.names) + f' {"none":>10}')
    for name, row in zip(ts.names, ts.confusion()):
        print(f'{name:>12} ' + ' '.join(f'{v:>10d}' for v in row))
    _cost(lib, args.calls)
    np.set_printoptions(precision=3)


if __name__ == '__main__':
    main()
