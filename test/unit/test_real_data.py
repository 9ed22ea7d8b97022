"""Real data that nobody on this project wrote: intprim's handwritten demonstrations.

The 100 files ``trajectory*.csv`` are not part of the repository; they are read in place from
``shared/datasets/intprim_handwritten`` next to the checkout; the test skips when that
folder is absent, and fails under ``CI=true`` (conftest ``shared_data``). x (column 0) is
observed, y (column 1) controlled; train on a seeded 80, evaluate on the other 20.
"""
import re

import numpy as np

from bip_ros.core.evaluation import aggregate, evaluate_sequence
from bip_ros.core.model import BipModel

def load_all(data):
    files = sorted(data.glob('trajectory*.csv'), key=lambda p: int(re.findall(r'\d+', p.name)[0]))
    return [np.loadtxt(f, delimiter=',') for f in files]


def test_handwritten_split_80_20_beats_the_prior_mean(shared_data):
    demos = load_all(shared_data('datasets', 'intprim_handwritten',
                                 what='the intprim handwritten data set'))
    assert len(demos) == 100
    perm = np.random.default_rng(0).permutation(len(demos))
    train, test = [demos[i] for i in perm[:80]], [demos[i] for i in perm[80:]]
    model = BipModel.train(train, [0], dof_names=['x', 'y'], n_basis=10)
    results = [evaluate_sequence(model, d)[0] for d in test]
    agg = aggregate(results)
    # The prior mean trajectory (no observation used) as the baseline, same convention.
    prior_rmse = []
    for d in test:
        T = d.shape[0]
        n = int(np.ceil(0.5 * T))
        prior = model.mean_trajectory(T)[:, 1]
        prior_rmse.append(np.sqrt(np.mean((prior[n:] - d[n:, 1]) ** 2)))
    assert agg['rmse_50'] < np.mean(prior_rmse)
    assert agg['phase_error_end'] < 0.15
