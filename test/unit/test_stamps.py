"""bip_ros.io.stamps at its boundaries: carry at the nanosecond rounding, negative times, huge
values, non-finite input, and the vectorised forms against the scalar ones."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bip_ros.io.stamps import (MAX_ARRAY_SEC, NS_PER_S, ns_to_parts, ns_to_sec, ns_to_sec_array,
                               parts_to_ns, parts_to_sec, parts_to_sec_array, sec_to_ns,
                               sec_to_ns_array, sec_to_parts, sec_to_parts_array)


@pytest.mark.parametrize('t, parts', [
    (1.9999999996, (2, 0)),                 # the carry: not (1, 0), a 1 s error
    (1.9999999994, (1, 999_999_999)),
    (0.9999999999, (1, 0)),
    (2.0, (2, 0)),
    (0.0, (0, 0)),
    (-0.0, (0, 0)),
    (1.5, (1, 500_000_000)),
    (1e-9, (0, 1)),
    (4e-10, (0, 0)),
    (-0.25, (-1, 750_000_000)),              # floor convention: nanosec always >= 0
    (-1.0, (-1, 0)),
    (-1e-9, (-1, 999_999_999)),
    (-2e-10, (0, 0)),                        # rounds up to 0 s, never (-1, 1e9)
    (-1.9999999996, (-2, 0)),
    (-0.9999999999, (-1, 0)),
])
def test_sec_to_parts_rounds_to_the_nanosecond_and_carries(t, parts):
    assert sec_to_parts(t) == parts
    assert sec_to_ns(t) == parts[0] * NS_PER_S + parts[1]
    sec, nsec = sec_to_parts_array(np.array([t]))
    assert (int(sec[0]), int(nsec[0])) == parts


def test_nanosec_is_always_in_range():
    for t in np.concatenate([np.linspace(-3, 3, 20001), 1.0 - np.logspace(-12, -8, 200),
                             -np.logspace(-12, -8, 200)]):
        sec, nsec = sec_to_parts(float(t))
        assert 0 <= nsec < NS_PER_S, t
        assert abs(parts_to_sec(sec, nsec) - t) <= 0.5e-9 + 1e-15 * abs(t)


def test_epoch_times_keep_the_float_resolution():
    t = 1_700_000_000.123456789          # a float near 1.7e9 s resolves about 0.24 us
    sec, nsec = sec_to_parts(t)
    assert sec == 1_700_000_000
    assert abs(nsec - 123_456_789) < 250
    assert parts_to_sec(sec, nsec) == t   # the nanosecond pair maps back to the same float


def test_huge_values_are_defined_for_scalars_and_refused_by_arrays():
    sec, nsec = sec_to_parts(1e300)
    assert sec == int(1e300) and nsec == 0
    assert sec_to_ns(-1e20) == -10**29
    assert sec_to_parts(2.0**40 + 0.5) == (2**40, 500_000_000)
    ok = np.array([MAX_ARRAY_SEC, -MAX_ARRAY_SEC])
    assert sec_to_ns_array(ok).tolist() == [sec_to_ns(v) for v in ok]
    for bad in (1e300, MAX_ARRAY_SEC + 2.0, -1e10):
        with pytest.raises(ValueError, match='int64'):
            sec_to_ns_array(np.array([0.0, bad]))
        with pytest.raises(ValueError, match='int64'):
            sec_to_parts_array(np.array([bad]))


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf, 'x', None])
def test_non_finite_or_non_numbers_raise_value_error(bad):
    with pytest.raises(ValueError):
        sec_to_ns(bad)
    with pytest.raises(ValueError):
        sec_to_parts(bad)
    if isinstance(bad, float):
        with pytest.raises(ValueError, match='finite'):
            sec_to_ns_array(np.array([1.0, bad]))
        with pytest.raises(ValueError, match='finite'):
            sec_to_parts_array(np.array([bad]))


def test_integer_conversions():
    assert ns_to_parts(1_999_999_999) == (1, 999_999_999)
    assert ns_to_parts(-1) == (-1, 999_999_999)
    assert ns_to_parts(np.int64(3 * NS_PER_S + 7)) == (3, 7)
    assert parts_to_ns(2, 5) == 2 * NS_PER_S + 5
    assert parts_to_ns(-1, 999_999_999) == -1
    assert parts_to_ns(1, 2 * NS_PER_S) == 3 * NS_PER_S      # nanosec >= 1e9 is added
    assert ns_to_sec(1_500_000_000) == 1.5
    assert ns_to_sec(NS_PER_S + 250_000_000, origin_ns=NS_PER_S) == 0.25
    assert parts_to_sec(-1, 750_000_000) == -0.25
    assert isinstance(ns_to_parts(np.int64(5))[0], int)


def test_empty_arrays():
    assert sec_to_ns_array(np.zeros(0)).shape == (0,)
    s, n = sec_to_parts_array(np.zeros(0))
    assert s.shape == n.shape == (0,) and s.dtype == n.dtype == np.int64
    assert parts_to_sec_array([], []).shape == (0,)
    assert ns_to_sec_array([]).shape == (0,)


_times = st.one_of(
    st.floats(-1e4, 1e4, allow_nan=False, allow_infinity=False),
    st.floats(-3e9, 3e9, allow_nan=False, allow_infinity=False),
    st.integers(-10**6, 10**6).map(lambda k: k / 1e9 + 0.5e-9),      # near-ties
    st.integers(-10**4, 10**4).map(lambda k: k - 4e-10),              # just below an integer
    st.integers(-10**4, 10**4).map(lambda k: k - 6e-10))


@settings(max_examples=300, deadline=None)
@given(st.lists(_times, min_size=0, max_size=40))
def test_vectorised_forms_equal_the_scalar_ones(ts):
    t = np.array(ts, dtype=float)
    ns = sec_to_ns_array(t)
    sec, nsec = sec_to_parts_array(t)
    assert ns.dtype == sec.dtype == nsec.dtype == np.int64
    assert ns.tolist() == [sec_to_ns(v) for v in ts]
    assert list(zip(sec.tolist(), nsec.tolist())) == [sec_to_parts(v) for v in ts]
    back = parts_to_sec_array(sec, nsec)
    assert back.tolist() == [parts_to_sec(s, n) for s, n in zip(sec.tolist(), nsec.tolist())]
    origin = 123_456_789_012
    rel = ns_to_sec_array(ns, origin)
    assert rel.tolist() == [ns_to_sec(n, origin) for n in ns.tolist()]


@settings(max_examples=300, deadline=None)
@given(st.integers(-4_000_000, 4_000_000), st.integers(0, NS_PER_S - 1))
def test_parts_survive_a_round_trip_through_seconds(sec, nsec):
    # below 2**22 s a double resolves better than half a nanosecond: the pair is recovered
    assert sec_to_parts(parts_to_sec(sec, nsec)) == (sec, nsec)
    assert ns_to_parts(parts_to_ns(sec, nsec)) == (sec, nsec)
