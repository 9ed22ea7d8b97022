"""The feasibility projection's anchor against the robot's reference (core/shaping.py): a
trajectory after a glide to rest starts where the robot is, not where the previous one was."""
import numpy as np
import pytest

from bip_ros.core.feasible import ReachableSet, outside_mask
from bip_ros.core.shaping import TrajectoryShaper

REST = np.array([1.5e5, 1.5e5])
TIMES = np.arange(10) * 0.1


def _reach():
    return ReachableSet(np.zeros(2), np.full(2, 6e5), np.full(2, 1e5), np.full(2, 1e5))


def _shaper(**kw):
    return TrajectoryShaper(_reach(), REST, lead_s=0.06, **{'tolerance_pa': 15e3, **kw})


def test_the_check_is_off_unless_a_tolerance_is_given():
    assert TrajectoryShaper(_reach(), REST).tolerance_pa == 0.0


def _high(shaper, stamp=0.0):
    """A first trajectory that takes the robot to 2.4e5 Pa (rate-limited from rest)."""
    return shaper(stamp, TIMES, np.full((10, 2), 4e5))[0]


def test_after_a_glide_to_rest_the_next_trajectory_starts_at_the_reference():
    for tol, expect_reanchor in ((15e3, True), (0.0, False)):
        sh = _shaper(tolerance_pa=tol)
        v1 = _high(sh)
        # 1.5 s later (no trajectory since: the smoother glided to rest), robot near rest
        ref = REST + 2e3
        sh.observe_reference(1.45, ref)
        v2, _ = sh(1.5, TIMES, np.full((10, 2), 4e5))
        if expect_reanchor:
            assert sh.reanchored == 1
            # reachable from where the robot is: the reference predicts the pressure for
            # 1.51 s, after the stamp, so the first sample is the reference itself
            np.testing.assert_allclose(v2[0], ref, atol=1.0)
            assert not outside_mask(TIMES, v2, _reach(), ref, 0.0).any()
        else:                           # the old behaviour: starts where v1 ended, far off
            assert sh.reanchored == 0
            assert np.all(v2[0] == pytest.approx(v1[-1]))
            assert np.all(np.abs(v2[0] - ref) > 80e3)


def test_a_reference_that_follows_the_previous_trajectory_changes_nothing():
    a, b = _shaper(), _shaper()
    _high(a)
    _high(b)
    # the reference at 0.3 s is what the trajectory says for 0.36 s (the lead), +- noise
    ref = np.full(2, 1.5e5 + 1e5 * 0.36) + np.array([3e3, -2e3])
    a.observe_reference(0.3, ref)
    va, _ = a(0.35, TIMES, np.full((10, 2), 3e5))
    vb, _ = b(0.35, TIMES, np.full((10, 2), 3e5))
    np.testing.assert_array_equal(va, vb)
    assert a.reanchored == 0


def test_a_new_interaction_starts_from_the_reference_when_the_robot_is_not_at_rest():
    sh = _shaper()
    _high(sh)
    sh.reset()
    still_up = REST + np.array([60e3, 0.0])     # the last glide has not ended
    sh.observe_reference(2.0, still_up)
    v, _ = sh(2.05, TIMES, np.full((10, 2), 1.5e5))
    assert sh.reanchored == 1
    assert v[0, 0] > REST[0] + 50e3            # from the reference, not a jump to rest
    # stale or malformed references are not used
    sh2 = _shaper()
    sh2.observe_reference(0.0, still_up)
    sh2.observe_reference(5.0, np.array([np.nan, 1.0]))
    v2, _ = sh2(3.0, TIMES, np.full((10, 2), 1.5e5))
    assert sh2.reanchored == 0 and v2[0, 0] == pytest.approx(REST[0])
