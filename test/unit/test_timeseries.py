"""bip_ros.io.timeseries: resampling several streams onto one time base (moved from
test_bags.py with ``resample``)."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bip_ros.io import bags
from bip_ros.io.timeseries import ResampleError, resample


def test_resample_linear_signals_exactly():
    rng = np.random.default_rng(3)
    ta = np.sort(rng.uniform(0.0, 5.0, 200))
    tb = np.sort(rng.uniform(0.5, 6.0, 300))
    a = np.column_stack([2 * ta + 1, -ta])
    b = (3 * tb - 2)[:, None]
    t, out = resample({'a': (ta, a), 'b': (tb, b, ['b'])}, 20.0)
    assert t[0] >= max(ta[0], tb[0]) - 1e-12 and t[-1] <= min(ta[-1], tb[-1]) + 1e-12
    np.testing.assert_allclose(np.diff(t), 0.05, atol=1e-12)
    assert min(ta[-1], tb[-1]) - t[-1] < 0.05
    np.testing.assert_allclose(out['a'], np.column_stack([2 * t + 1, -t]), atol=1e-9)
    np.testing.assert_allclose(out['b'][:, 0], 3 * t - 2, atol=1e-9)


@settings(max_examples=30, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31), rate=st.floats(1.0, 200.0),
       slope=st.floats(-1e3, 1e3), offset=st.floats(-1e5, 1e5))
def test_resample_reproduces_any_linear_signal(seed, rate, slope, offset):
    rng = np.random.default_rng(seed)
    ta = np.concatenate([[0.0, 3.0], rng.uniform(0.0, 3.0, 50)])  # unsorted on purpose
    tb = np.concatenate([[0.2, 2.5], rng.uniform(0.2, 2.5, 80)])
    t, out = resample({'a': (ta, slope * ta + offset), 'b': (tb, -tb)}, rate)
    assert t[0] >= 0.2 - 1e-9 and t[-1] <= 2.5 + 1e-9
    assert np.all(np.diff(t) > 0)
    np.testing.assert_allclose(out['a'][:, 0], slope * t + offset, atol=1e-6 * (1 + abs(offset)))
    np.testing.assert_allclose(out['b'][:, 0], -t, atol=1e-9)


def test_resample_sorts_and_drops_duplicate_stamps():
    t = np.array([0.0, 0.2, 0.1, 0.3, 0.3, 0.4, 0.5])
    x = np.array([0.0, 2.0, 1.0, 3.0, 99.0, 4.0, 5.0])
    base, out = resample({'x': (t, x)}, 10.0)
    np.testing.assert_allclose(base, [0, 0.1, 0.2, 0.3, 0.4, 0.5], atol=1e-12)
    np.testing.assert_allclose(out['x'][:, 0], [0, 1, 2, 3, 4, 5], atol=1e-9)


def test_resample_anchors_on_reference_stamps():
    ta = 0.013 + np.arange(100) / 30.0
    tb = 0.1 + np.arange(1000) / 100.0                  # starts after the reference
    base, _ = resample({'hand': (ta, ta), 'state': (tb, tb)}, 30.0, reference='hand')
    np.testing.assert_allclose(base, ta[ta >= 0.1], atol=1e-12)


@pytest.mark.parametrize('streams, rate, match', [
    ({}, 30.0, 'no streams'),
    ({'a': (np.arange(3.0), np.arange(3.0))}, 0.0, 'positive'),
    ({'a': (np.arange(3.0), np.arange(3.0))}, float('nan'), 'positive'),
    ({'a': (np.zeros(3), np.arange(3.0))}, 10.0, 'fewer than 2'),
    ({'a': (np.arange(3.0), np.arange(3.0)),
      'b': (np.arange(3.0) + 10, np.arange(3.0))}, 10.0, 'do not overlap'),
])
def test_resample_rejects(streams, rate, match):
    with pytest.raises(ResampleError, match=match):
        resample(streams, rate)


def test_resample_errors_are_value_errors_and_bags_reexports_resample():
    assert issubclass(ResampleError, ValueError)
    assert bags.resample is resample
