"""The paper's metrics and the alpha-beta smoother."""
import numpy as np
import pytest

from bip_ros.core.metrics import (checkpoint_counts, pearson_matrix, sliding_pearson,
                                  sliding_variance, time_to_completion)
from bip_ros.core.smoother import AlphaBetaSmoother


def test_sliding_variance_matches_numpy():
    x = np.random.default_rng(0).normal(size=(50, 3))
    v = sliding_variance(x, 7)
    ref = np.array([x[k:k + 7].var(axis=0) for k in range(44)])
    np.testing.assert_allclose(v, ref, atol=1e-12)


def test_time_to_completion_is_the_start_of_the_first_quiet_window():
    rate = 30.0
    t = np.arange(300) / rate                       # 10 s
    human = np.where(t < 4.0, np.sin(3 * t), np.sin(12.0))[:, None] * np.ones((1, 3))
    robot = np.where(t < 3.0, t, 3.0)[:, None] * np.ones((1, 2))
    ttc = time_to_completion({'human': human, 'robot': robot},
                             {'human': 1e-3, 'robot': 1e-3}, rate)
    # the human keeps moving until 4 s; the first fully quiet 2 s window starts a bit before
    assert 0.3 < ttc <= 4.0 / (t[-1])
    moving = time_to_completion({'human': np.sin(t)[:, None]}, {'human': 1e-6}, rate)
    assert moving == 1.0
    still = time_to_completion({'human': np.zeros((300, 1))}, {'human': 1e-6}, rate)
    assert 0.0 < still < 0.01


def test_checkpoint_counts_follow_the_interface():
    assert checkpoint_counts(100) == [25, 50, 75, 100]
    assert checkpoint_counts(101) == [26, 51, 76, 101]


def test_pearson_matrix_matches_numpy_and_handles_constant_columns():
    x = np.random.default_rng(1).normal(size=(40, 3))
    x = np.column_stack([x, np.ones(40)])
    r = pearson_matrix(x)
    np.testing.assert_allclose(r[:3, :3], np.corrcoef(x[:, :3].T), atol=1e-12)
    assert np.all(r[3] == 0) and np.all(r[:, 3] == 0)


def test_sliding_pearson():
    t = np.linspace(0, 10, 200)
    a, b = np.sin(t), -np.sin(t) + 0.01 * np.cos(40 * t)
    r = sliding_pearson(a, b, 20)
    assert r.shape == (181,) and np.nanmax(r) < -0.9
    assert np.all(np.isnan(sliding_pearson(np.ones(30), t[:30], 10)))


def test_alpha_beta_smoother_converges_without_jumps():
    s = AlphaBetaSmoother(alpha=0.4, beta=0.05)
    s.reset(np.zeros(2))
    xs = [s.step(np.array([1.0, -2.0]), 0.1) for _ in range(200)]
    np.testing.assert_allclose(xs[-1], [1.0, -2.0], atol=1e-3)
    steps = np.abs(np.diff(np.array(xs), axis=0))
    assert steps.max() <= 0.4 * 2.0 + 1e-9           # first step is at most alpha * jump


def test_alpha_beta_smoother_refuses_unstable_gains():
    with pytest.raises(ValueError):
        AlphaBetaSmoother(alpha=1.5)
    with pytest.raises(ValueError):
        AlphaBetaSmoother(alpha=0.5, beta=3.5)
