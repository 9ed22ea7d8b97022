#!/usr/bin/env python3
"""Real data nobody here wrote: intprim's handwritten demos, seeded 80/20 split, via the CLI.

    python bench/handwritten.py [--data DIR] [--seed 0]

Runs `bip-ros train` on 80 files (x observed, y controlled) and `bip-ros evaluate` on the
other 20, and prints the aggregate metrics. The data set (100 files trajectory*.csv) is not
part of the repository; DIR defaults to shared/datasets/intprim_handwritten next to the
checkout. It is read in place, never copied.
"""
import argparse
import json
import re
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from bip_ros.cli import main as cli  # noqa: E402

DEFAULT = Path(__file__).resolve().parents[2] / 'shared' / 'datasets' / 'intprim_handwritten'


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--data', type=Path, default=DEFAULT)
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--n-basis', default='10')
    args = ap.parse_args()
    files = sorted(args.data.glob('trajectory*.csv'), key=lambda p: int(re.findall(r'\d+', p.name)[0]))
    if len(files) < 100:
        sys.exit(f'handwritten.py: needs the intprim handwritten data set (100 files '
                 f'trajectory*.csv, not in the repository) in {args.data}; pass --data DIR')
    perm = np.random.default_rng(args.seed).permutation(len(files))
    train = [str(files[i]) for i in perm[:80]]
    test = [str(files[i]) for i in perm[80:]]
    with tempfile.TemporaryDirectory() as tmp:
        model, out = Path(tmp) / 'model', Path(tmp) / 'eval.json'
        if cli(['train', *train, '--observed-columns', '0:1', '--n-basis', args.n_basis,
                '--out', str(model), '--quiet']) != 0:
            sys.exit('handwritten.py: bip-ros train failed on the data set (its error is above)')
        if cli(['evaluate', '--model', str(model), *test, '--json', str(out), '--quiet']) != 0:
            sys.exit('handwritten.py: bip-ros evaluate failed (its error is above)')
        agg = json.loads(out.read_text())['aggregate']
    ys = np.concatenate([np.loadtxt(f, delimiter=',')[:, 1] for f in test])
    print(f'{len(train)} train / {len(test)} test files, y spread (std) {ys.std():.3f}')
    for k in ('rmse_25', 'rmse_50', 'rmse_75', 'rmse_100', 'phase_error_end',
              'update_ms_mean', 'update_ms_p99'):
        print(f'{k:>16}: {agg[k]:.4f}')


if __name__ == '__main__':
    main()
