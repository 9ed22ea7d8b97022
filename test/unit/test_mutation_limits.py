"""PressureLimiter / clamp_valve behaviours that mutation testing found unchecked: one each."""
import re

import numpy as np
import pytest

from bip_ros.control.limits import PressureLimiter, clamp_valve, valve_bounds


def limiter(**kw) -> PressureLimiter:
    """Two muscles, [0, 1000] Pa, 1000 Pa/s, safe 100 Pa, max_dt 1 s (exact binary numbers)."""
    args = dict(min_pa=[0.0, 0.0], max_pa=[1000.0, 1000.0], max_rate_pa_s=[1000.0, 1000.0],
                safe_pa=[100.0, 100.0], max_dt_s=1.0)
    args.update(kw)
    return PressureLimiter(**args)


def exact(message: str) -> str:
    """A ``match`` pattern for exactly ``message``."""
    return '^' + re.escape(message) + '$'


def refused(message, **kw):
    with pytest.raises(ValueError, match=exact(message)):
        limiter(**kw)


def test_target_above_max_counts_a_clamp_hit_and_no_rate_hit():
    lim = limiter()
    out = lim.apply([1500.0, 500.0], 1.0)           # step allowed 1000 Pa: no rate limit
    np.testing.assert_array_equal(out, [1000.0, 500.0])
    assert lim.counters.clamp_hits == 1 and lim.counters.rate_hits == 0


def test_clamped_target_is_what_the_rate_limit_measures():
    lim = limiter()
    out = lim.apply([5000.0, 100.0], 0.9)            # clamp to 1000: 900 Pa away, 900 allowed
    np.testing.assert_array_equal(out, [1000.0, 100.0])
    assert lim.counters.rate_hits == 0


def test_a_step_of_exactly_the_allowed_size_is_not_rate_limited():
    lim = limiter()
    np.testing.assert_array_equal(lim.apply([600.0, 100.0], 0.5), [600.0, 100.0])
    assert lim.counters.rate_hits == 0


def test_counters_accumulate_over_calls():
    lim = limiter()
    for _ in range(2):
        lim.apply([np.nan, 100.0], 0.1)
        lim.apply([1.0, 2.0, 3.0], 0.1)
        lim.apply([100.0, 100.0], -1.0)
        lim.apply([100.0, 100.0], 5.0)
    c = lim.counters
    assert (c.nonfinite_hits, c.shape_hits, c.dt_hits) == (2, 2, 4)


def test_dt_equal_to_max_dt_is_not_a_dt_hit():
    lim = limiter()
    lim.apply([100.0, 100.0], 1.0)
    assert lim.counters.dt_hits == 0


def test_two_dimensional_target_gives_a_flat_output():
    lim = limiter()
    out = lim.apply(np.array([[200.0, 300.0]]), 1.0)
    assert out.shape == (2,) and lim.output.shape == (2,)
    np.testing.assert_array_equal(out, [200.0, 300.0])


def test_step_allowed_uses_the_sanitised_dt_and_counts_nothing():
    lim = limiter()
    np.testing.assert_array_equal(lim.step_allowed(0.25), [250.0, 250.0])
    np.testing.assert_array_equal(lim.step_allowed(3.0), [1000.0, 1000.0])
    np.testing.assert_array_equal(lim.step_allowed(float('nan')), [0.0, 0.0])
    assert lim.counters.dt_hits == 0


def test_default_max_dt_is_50_ms():
    assert PressureLimiter([0.0], [1.0], [1.0], [0.0]).max_dt_s == 0.05


def test_all_scalar_limits_are_refused():
    with pytest.raises(ValueError, match=exact('min_pa: expected a non-empty 1-D array, got shape ()')):
        PressureLimiter(0.0, 1.0, 1.0, 0.0)


def test_scalar_limits_broadcast_to_the_muscle_count_of_another_argument():
    lim = PressureLimiter(0.0, [1000.0, 2000.0], 10.0, 0.0)
    np.testing.assert_array_equal(lim.min_pa, [0.0, 0.0])
    np.testing.assert_array_equal(lim.max_rate_pa_s, [10.0, 10.0])


def test_one_muscle_limiter_broadcasts_scalars_to_the_length_of_min_pa():
    lim = PressureLimiter([0.0], 5.0, 1.0, 0.0)
    np.testing.assert_array_equal(lim.max_pa, [5.0])
    np.testing.assert_array_equal(lim.safe_pa, [0.0])


def test_limits_are_read_only():
    lim = limiter()
    for arr in (lim.min_pa, lim.max_pa, lim.max_rate_pa_s, lim.safe_pa):
        with pytest.raises(ValueError):
            arr[0] = 1.0


@pytest.mark.parametrize('kw, message', [
    ({'max_rate_pa_s': [np.inf, 1.0]}, 'max_rate_pa_s: non-finite values at muscle indices [0]'),
    ({'safe_pa': [100.0, np.nan]}, 'safe_pa: non-finite values at muscle indices [1]'),
    ({'min_pa': [0.0, 2000.0]}, 'min_pa > max_pa at muscle indices [1]'),
    ({'safe_pa': [-1.0, 100.0]}, 'safe_pa outside [min_pa, max_pa] at muscle indices [0]'),
    ({'safe_pa': [100.0, 1001.0]}, 'safe_pa outside [min_pa, max_pa] at muscle indices [1]'),
    ({'max_rate_pa_s': [1.0, 0.0]}, 'max_rate_pa_s must be > 0, not at muscle indices [1]'),
    ({'max_dt_s': 0.0}, 'max_dt_s must be finite and > 0, got 0.0'),
    ({'max_dt_s': -1.0}, 'max_dt_s must be finite and > 0, got -1.0'),
    ({'max_dt_s': float('nan')}, 'max_dt_s must be finite and > 0, got nan'),
])
def test_bad_limits_are_refused_with_their_reason(kw, message):
    refused(message, **kw)


@pytest.mark.parametrize('kw', [
    {'min_pa': [1000.0, 0.0], 'safe_pa': [1000.0, 100.0]},     # min == max == safe
    {'safe_pa': [0.0, 1000.0]},                                 # safe at min and at max
    {'max_rate_pa_s': [0.5, 1.0]},                              # slow but positive
])
def test_boundary_limits_are_accepted(kw):
    limiter(**kw)


def test_reset_with_a_bad_pressure_names_it():
    with pytest.raises(ValueError, match=exact('reset pressure: non-finite values at muscle indices [0]')):
        limiter().reset([np.nan, 1.0])


# ---------------------------------------------------------------------- clamp_valve

def test_clamp_valve_returns_floats_with_nan_neutral():
    out = clamp_valve([2, -3, 0], -1, 1)
    assert out.dtype == np.float64
    np.testing.assert_array_equal(out, [1.0, -1.0, 0.0])
    out = clamp_valve([np.nan, 0.5], -1, 1)
    assert out.dtype == np.float64
    np.testing.assert_array_equal(out, [0.0, 0.5])


def test_clamp_valve_accepts_equal_bounds():
    np.testing.assert_array_equal(clamp_valve([0.2, np.nan], 0.5, 0.5), [0.5, 0.5])


def test_clamp_valve_refuses_crossed_bounds():
    with pytest.raises(ValueError, match='^clamp_valve: lo > hi$'):
        clamp_valve([0.0], 1.0, 0.0)


# --- valve_bounds: the driver's valve command bounds (the one home of the clamp) ---------------

def test_valve_bounds_cap_the_valve_at_each_muscles_limit_and_keep_out_min():
    lo, hi = valve_bounds(0.0, 700_000.0, [400_000.0, 600_000.0, 800_000.0])
    assert lo.tolist() == [0.0, 0.0, 0.0]
    assert hi.tolist() == [400_000.0, 600_000.0, 700_000.0]


def test_valve_bounds_accept_out_min_equal_to_a_limit():
    lo, hi = valve_bounds(400_000.0, 700_000.0, [400_000.0, 500_000.0])
    assert lo.tolist() == [400_000.0, 400_000.0]
    assert hi.tolist() == [400_000.0, 500_000.0]


def test_valve_bounds_refuse_out_min_above_a_limit_with_the_exact_message():
    with pytest.raises(ValueError) as exc:
        valve_bounds(450_000.0, 700_000.0, [400_000.0, 500_000.0])
    assert str(exc.value) == 'valve bounds: out_min above a muscle limit'


@pytest.mark.parametrize('max_pa,message', [
    ([400_000.0, float('nan')], 'max_pa: non-finite values at muscle indices [1]'),
    ('high', "max_pa: not numeric (could not convert string to float: 'high')"),
])
def test_valve_bounds_name_max_pa_in_their_errors(max_pa, message):
    with pytest.raises(ValueError) as exc:
        valve_bounds(0.0, 700_000.0, max_pa)
    assert str(exc.value) == message
