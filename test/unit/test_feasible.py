"""The reachable set and the feasibility projection (core/feasible.py, core/shaping.py)."""
import numpy as np
import pytest

from bip_ros.core.feasible import ReachableSet, clipped_std, outside_mask, project
from bip_ros.core.shaping import TrajectoryShaper


def _reference_project(times, values, lo, hi, rise, fall, anchor, anchor_dt):
    """Slow, obviously correct: scalar loops, one muscle and one sample at a time."""
    n_pts, n = values.shape
    out = np.zeros_like(values)
    for j in range(n):
        prev, prev_t = (None, None) if anchor is None else (min(max(anchor[j], lo[j]), hi[j]),
                                                             times[0] - anchor_dt)
        for k in range(n_pts):
            x = values[k, j]
            if prev is not None:
                dt = times[k] - prev_t
                x = min(max(x, prev - fall[j] * dt), prev + rise[j] * dt)
            x = min(max(x, lo[j]), hi[j])
            out[k, j] = x
            prev, prev_t = x, times[k]
    return out


@pytest.mark.parametrize('seed', range(5))
def test_project_matches_reference_and_is_feasible(seed):
    rng = np.random.default_rng(seed)
    n, m = 6, 40
    reach = ReachableSet(np.zeros(n), rng.uniform(3e5, 6e5, n), rng.uniform(2e5, 1e6, n),
                         rng.uniform(2e5, 1e6, n))
    times = np.cumsum(rng.uniform(0.02, 0.2, m)) - 0.02
    values = rng.normal(3e5, 2e5, (m, n))
    anchor = rng.uniform(0, 6e5, n)
    for anc in (None, anchor):
        got = project(times, values, reach, anc, 0.05)
        ref = _reference_project(times, values, reach.lo, reach.hi, reach.rise, reach.fall,
                                 anc, 0.05)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-6)
        assert not outside_mask(times, got, reach, anc, 0.05).any()
    # the raw values violate it (the check can fail)
    assert outside_mask(times, values, reach, anchor, 0.05).any()


def test_feasible_values_are_unchanged_and_std_widens_only_where_clipped():
    reach = ReachableSet(np.zeros(2), np.full(2, 5e5), np.full(2, 1e5), np.full(2, 1e5))
    times = np.arange(5) * 0.1
    values = np.column_stack([2e5 + 5e3 * np.arange(5), 2e5 + 4e4 * np.arange(5)])
    out = project(times, values, reach, values[0], 0.0)
    np.testing.assert_array_equal(out[:, 0], values[:, 0])
    assert np.all(np.diff(out[:, 1]) <= 1e4 + 1e-9)
    std = clipped_std(values, out, np.full(values.shape, 100.0))
    np.testing.assert_allclose(std[:, 0], 100.0)
    assert np.all(std[1:, 1] > 100.0)


def test_shaper_chains_from_the_previous_trajectory_and_resets_to_rest():
    reach = ReachableSet(np.zeros(1), np.full(1, 6e5), np.full(1, 1e5), np.full(1, 1e5))
    shaper = TrajectoryShaper(reach, np.array([1.5e5]))
    times = np.arange(10) * 0.1
    v1, _ = shaper(0.0, times, np.full((10, 1), 4e5))
    assert v1[0, 0] == pytest.approx(1.5e5) and v1[-1, 0] == pytest.approx(2.4e5)
    v2, _ = shaper(0.5, times, np.full((10, 1), 4e5))
    assert v2[0, 0] == pytest.approx(2.0e5)
    shaper.reset()
    v3, _ = shaper(0.6, times, np.full((10, 1), 4e5))
    assert v3[0, 0] == pytest.approx(1.5e5)


def test_closed_loop_publishes_no_sample_outside_the_reachable_set(default_model_path=None):
    """Every published trajectory of the closed loop, feasibility on, over new partners at
    every speed: 0 samples outside; off: some (the check is not vacuous)."""
    from bip_ros import paths
    from bip_ros.core.model import BipModel
    from bip_ros.experiment.lag import measure
    from bip_ros.sim.protocol import Simulator
    model = BipModel.load(paths.default_model_path())
    sim = Simulator.load(0)
    on = measure(model, sim, True, n_new=1, duration_s=6.0)
    assert sum(r.stats.n_samples for r in on) > 1000
    assert sum(r.stats.n_outside for r in on) == 0
    off = measure(model, sim, False, n_new=1, duration_s=6.0)
    assert sum(r.stats.n_outside for r in off) > 0
