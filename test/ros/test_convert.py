"""bip_ros.ros.convert at the stamp boundaries: Time/Duration messages carry, refuse what
int32 seconds cannot hold, and trajectory point times round-trip."""
from __future__ import annotations

import math

import numpy as np
import pytest
from trajectory_msgs.msg import JointTrajectory

from bip_ros.ros.convert import (TrajectoryBuilder, point_times, sec_to_duration, sec_to_stamp,
                                 stamp_to_sec, trajectory_arrays)


@pytest.mark.parametrize('t, sec, nsec', [(1.9999999996, 2, 0), (1.5, 1, 500_000_000),
                                          (-0.25, -1, 750_000_000), (0.0, 0, 0),
                                          (2**31 - 1 + 0.25, 2**31 - 1, 250_000_000)])
def test_stamp_and_duration_messages_carry(t, sec, nsec):
    for make in (sec_to_stamp, sec_to_duration):
        m = make(t)
        assert (m.sec, m.nanosec) == (sec, nsec)
        assert stamp_to_sec(m) == pytest.approx(t, abs=1e-9)


@pytest.mark.parametrize('t', [2.0**31, -2.0**31 - 1.0, 1e300, math.nan, math.inf])
def test_stamps_outside_int32_seconds_or_not_finite_raise(t):
    for make in (sec_to_stamp, sec_to_duration):
        with pytest.raises(ValueError):
            make(t)


def test_trajectory_times_carry_and_read_back():
    times = np.array([0.0, 0.9999999996, 1.9999999996, 2.5, 1e5 + 0.1])
    pos = np.arange(10.0).reshape(5, 2)
    msg = TrajectoryBuilder(['a', 'b']).build(times, pos, sec_to_stamp(3.0))
    parts = [(p.time_from_start.sec, p.time_from_start.nanosec) for p in msg.points]
    assert parts == [(0, 0), (1, 0), (2, 0), (2, 500_000_000), (100000, 100_000_000)]
    np.testing.assert_allclose(point_times(msg), times, rtol=0, atol=1e-9)
    t, p = trajectory_arrays(msg)
    assert np.array_equal(t, point_times(msg)) and np.array_equal(p, pos)
    assert point_times(JointTrajectory()).shape == (0,)
