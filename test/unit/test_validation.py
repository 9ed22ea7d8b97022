"""Input validators: each bad class rejected with its reason, good input passes."""
import math

import numpy as np
import pytest

from bip_ros.control.validation import (RateGuard, StampChecker, ThrottledCounter,
                                        ValidationError, check_names, check_vector)


def reason_of(fn, *a, **kw):
    with pytest.raises(ValidationError) as exc:
        fn(*a, **kw)
    assert str(exc.value)          # a human-readable line
    return exc.value.reason


# ---- check_vector ---------------------------------------------------------------------------

def test_check_vector_good():
    out = check_vector([1, 2.5, 3], 3, 'p', lo=0, hi=[5, 5, 3])
    assert out.dtype == float and out.tolist() == [1.0, 2.5, 3.0]
    assert isinstance(out, np.ndarray)


@pytest.mark.parametrize('values, kw, reason', [
    ([1, 'a', 3], {}, 'type'),
    (None, {}, 'shape'),
    ([[1, 2, 3]], {}, 'shape'),
    ([1, 2], {}, 'length'),
    ([1, 2, 3, 4], {}, 'length'),
    ([1, math.nan, 3], {}, 'nonfinite'),
    ([1, math.inf, 3], {}, 'nonfinite'),
    ([1, -math.inf, 3], {}, 'nonfinite'),
    ([1, 2, 3], {'lo': 2}, 'range'),
    ([1, 2, 3], {'hi': [5, 1, 5]}, 'range'),
    ([10 ** 400, 0, 0], {}, 'type'),
])
def test_check_vector_rejects(values, kw, reason):
    assert reason_of(check_vector, values, 3, 'pressure', **kw) == reason


def test_check_vector_message_names_the_field_and_index():
    with pytest.raises(ValidationError, match=r'pressure: .* index 1'):
        check_vector([1, 9, 3], 3, 'pressure', hi=5)


def test_validation_error_is_value_error():
    assert issubclass(ValidationError, ValueError)


# ---- check_names ----------------------------------------------------------------------------

EXPECTED = ['m0', 'm1', 'm2', 'm3']


def test_check_names_reorders():
    names = ['m2', 'm0', 'm3', 'm1']
    positions = np.array([20.0, 0.0, 30.0, 10.0])
    idx = check_names(names, EXPECTED)
    assert positions[idx].tolist() == [0.0, 10.0, 20.0, 30.0]
    assert check_names(EXPECTED, EXPECTED).tolist() == [0, 1, 2, 3]


@pytest.mark.parametrize('names, reason', [
    (['m0', 'm1', 'm2'], 'missing'),
    ([], 'missing'),
    (['m0', 'm1', 'm2', 'm3', 'x'], 'unknown'),
    (['m0', 'm1', 'm2', 'x'], 'unknown'),
    (['m0', 'm1', 'm2', 'm2'], 'duplicate'),
    (['m0', 'm1', 'm2', 'm3', 'm0'], 'duplicate'),
    (['m0', 'm1', 'm2', 3], 'type'),
    (None, 'type'),
])
def test_check_names_rejects(names, reason):
    assert reason_of(check_names, names, EXPECTED) == reason


def test_check_names_message_lists_the_names():
    with pytest.raises(ValidationError, match="missing names: \\['m3'\\]"):
        check_names(['m0', 'm1', 'm2'], EXPECTED)
    with pytest.raises(ValueError, match='expected_names contains duplicates'):
        check_names(['a'], ['a', 'a'])


# ---- StampChecker ---------------------------------------------------------------------------

def test_stamp_checker():
    sc = StampChecker(max_future_s=0.05, max_age_s=0.5)
    assert sc.check(10.0, 10.0) == 10.0
    assert sc.check(10.01, 10.02) == 10.01
    assert reason_of(sc.check, 10.2, 10.1) == 'future'
    assert reason_of(sc.check, 9.0, 10.1) == 'stale'
    assert reason_of(sc.check, 10.005, 10.1) == 'out_of_order'
    assert reason_of(sc.check, 10.01, 10.1) == 'duplicate'
    assert reason_of(sc.check, math.nan, 10.1) == 'nonfinite'
    assert reason_of(sc.check, 10.05, math.inf) == 'nonfinite'
    assert reason_of(sc.check, 'x', 10.1) == 'nonfinite'
    assert sc.check(10.05, 10.1) == 10.05        # rejections did not advance the last stamp
    sc.reset()
    assert sc.check(9.9, 10.1) == 9.9


@pytest.mark.parametrize('kw', [dict(max_future_s=-1, max_age_s=1),
                                dict(max_future_s=0, max_age_s=math.nan)])
def test_stamp_checker_rejects_bad_config(kw):
    with pytest.raises(ValueError):
        StampChecker(**kw)


# ---- RateGuard ------------------------------------------------------------------------------

def test_rate_guard_passes_expected_rate():
    g = RateGuard(max_rate_hz=120.0, burst=5)
    assert all(g.allow(k / 100.0) for k in range(1000))    # 100 Hz stream
    assert g.dropped == 0


def test_rate_guard_cuts_flood_at_ten_times_rate():
    g = RateGuard(max_rate_hz=120.0, burst=5)
    allowed = sum(g.allow(k / 1000.0) for k in range(2000))  # 1000 Hz flood for 2 s
    assert 120 * 2 <= allowed <= 120 * 2 + 5 + 1
    assert g.dropped == 2000 - allowed


def test_rate_guard_burst_and_time_going_back():
    g = RateGuard(max_rate_hz=10.0, burst=3)
    assert [g.allow(5.0) for _ in range(4)] == [True, True, True, False]
    assert not g.allow(4.0)            # clock went back: no refill
    assert not g.allow(math.nan)
    assert g.allow(5.11)               # >= 0.1 s at 10 Hz: one token


@pytest.mark.parametrize('kw', [dict(max_rate_hz=0, burst=1), dict(max_rate_hz=10, burst=0),
                                dict(max_rate_hz=math.inf, burst=1),
                                dict(max_rate_hz=10, burst=1.5)])
def test_rate_guard_rejects_bad_config(kw):
    with pytest.raises(ValueError):
        RateGuard(**kw)


# ---- ThrottledCounter -----------------------------------------------------------------------

def test_throttled_counter():
    c = ThrottledCounter(period_s=1.0)
    assert c.count('nonfinite', 0.0) is True            # first one logs
    c.logged('nonfinite')
    assert [c.count('nonfinite', 0.1 * k) for k in range(1, 10)] == [False] * 9
    assert c.suppressed('nonfinite') == 9
    assert c.count('stale', 0.5) is True                # reasons throttled independently
    assert c.count('nonfinite', 1.0) is True            # period elapsed
    assert c.suppressed('nonfinite') == 10
    c.logged('nonfinite')
    assert c.suppressed('nonfinite') == 0
    assert c.counts == {'nonfinite': 11, 'stale': 1} and c.total == 12
    assert c.summary() == 'nonfinite=11 stale=1'
    assert c.count('nonfinite', 0.2) is True            # clock went back: log rather than go mute
    assert ThrottledCounter().summary() == 'none'


# ---- the ROS-free rule ----------------------------------------------------------------------
