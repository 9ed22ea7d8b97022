#!/usr/bin/env python3
"""Filter speed: one update + roll-out of all controlled DoFs, at the paper's size and scaled.

Prints mean / p50 / p99 per call (ms) for the structured filter, eBIP (the ensemble filter,
at the shipped ensemble size and at the others of ``--ensemble-sizes``) and the dense
reference EKF at the paper's size for comparison, a scaling table over state dimension and
over the number of observed DoFs, and the time to train on 108 demonstrations.

    python bench/filter_speed.py [--calls 600] [--threads 1] [--ensemble-sizes 64,128,256,512]

Timings on shared VMs vary with CPU steal: compare the figures of one run as ratios.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--calls', type=int, default=600, help='timed calls per configuration')
    ap.add_argument('--threads', type=int, default=1, help='BLAS threads (one core: 1)')
    ap.add_argument('--no-dense', action='store_true', help='skip the dense reference')
    ap.add_argument('--ensemble-sizes', default='64,128,256,512',
                    help='eBIP ensemble sizes timed at the paper size (comma separated)')
    args = ap.parse_args()
    for var in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS'):
        os.environ[var] = str(args.threads)
    import numpy as np

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / 'test'))
    from bip_ros.core.ebip import DEFAULT_ENSEMBLE_SIZE
    from bip_ros.core.filter import BipFilter
    from bip_ros.core.filters import make_filter
    from bip_ros.core.model import BipModel

    rng = np.random.default_rng(0)

    def demos(n_dof, n=108, T=300):
        t = np.linspace(0, 1, T)[:, None]
        out = []
        for _ in range(n):
            a = rng.normal(1.0, 0.3, size=(1, n_dof))
            out.append(np.sin(np.pi * t * (1 + 0.05 * np.arange(n_dof))) * a
                       + 0.01 * rng.normal(size=(T, n_dof)))
        return out

    def time_filter(model, data, calls, make=BipFilter):
        """Each call: assimilate one observation, then roll out over the remaining samples."""
        f = make(model)
        T = data.shape[0]
        obs = model.observed_idx
        ms = []
        k = 0
        for _ in range(calls):
            if k == T - 1:
                f.reset()
                k = 0
            t0 = time.perf_counter()
            f.assimilate(data[k, obs], 1 / 30)
            f.rollout(n_samples=T - 1 - k)
            ms.append((time.perf_counter() - t0) * 1e3)
            k += 1
        return np.array(ms)

    def row(label, ms):
        print(f'{label:<34} {ms.mean():8.3f} {np.percentile(ms, 50):8.3f} '
              f'{np.percentile(ms, 99):8.3f}')

    print(f'# numpy {np.__version__}, BLAS threads {args.threads}, {args.calls} calls each')
    train = demos(30)
    t0 = time.perf_counter()
    model = BipModel.train(train, slice(0, 3), n_basis=15)
    t_train = time.perf_counter() - t0
    print(f'\n## Paper size: 30 DoFs x 15 bases, 3 observed -> state {model.state_dim}')
    print(f'{"":<34} {"mean":>8} {"p50":>8} {"p99":>8}  (ms per update + roll-out of 27 DoFs)')
    row('structured filter', time_filter(model, train[0], args.calls))
    sizes = sorted({int(v) for v in args.ensemble_sizes.split(',') if v} | {DEFAULT_ENSEMBLE_SIZE})
    for size in sizes:
        label = f'eBIP, {size} members' + (' (shipped)' if size == DEFAULT_ENSEMBLE_SIZE else '')
        row(label, time_filter(model, train[0], args.calls,
                               lambda m, e=size: make_filter(m, 'ebip', ensemble_size=e)))
    if not args.no_dense:
        from dense_ekf import DenseEkf
        from bip_ros.core.filter_config import FilterConfig
        dense = DenseEkf(model, FilterConfig())
        ms = []
        f = BipFilter(model)
        for k in range(min(args.calls, 100)):
            t0 = time.perf_counter()
            dense.predict(1 / 30)
            dense.update(train[0][k, :3])
            f._evaluate(np.linspace(0, 1, 299 - k), np.zeros(299 - k), False)  # same roll-out
            ms.append((time.perf_counter() - t0) * 1e3)
        row('dense reference EKF (Joseph)', np.array(ms))
    print(f'training on 108 demonstrations: {t_train * 1e3:.1f} ms')

    print('\n## Scaling over state dimension (3 observed DoFs, 15 bases per DoF)')
    print(f'{"DoFs":>5} {"state":>6} {"mean":>8} {"p50":>8} {"p99":>8} {"train ms":>9}')
    for n_dof in (6, 10, 20, 30, 60, 100, 133):
        d = demos(n_dof, n=40, T=200)
        t0 = time.perf_counter()
        m = BipModel.train(d, slice(0, 3), n_basis=15)
        tt = (time.perf_counter() - t0) * 1e3
        ms = time_filter(m, d[0], args.calls // 2)
        print(f'{n_dof:>5} {m.state_dim:>6} {ms.mean():8.3f} {np.percentile(ms, 50):8.3f} '
              f'{np.percentile(ms, 99):8.3f} {tt:9.1f}')

    print('\n## Scaling over observed DoFs (30 DoFs, 15 bases)')
    print(f'{"obs":>5} {"mean":>8} {"p50":>8} {"p99":>8}')
    for n_obs in (1, 3, 6, 10, 15):
        m = BipModel.train(train[:40], slice(0, n_obs), n_basis=15)
        ms = time_filter(m, train[0], args.calls // 2)
        print(f'{n_obs:>5} {ms.mean():8.3f} {np.percentile(ms, 50):8.3f} {np.percentile(ms, 99):8.3f}')


if __name__ == '__main__':
    main()
