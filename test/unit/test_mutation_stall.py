"""The stall rule (StallReseed, PressureLimiter.reseed, SafetySupervisor.reseed) and the
e-stop vent flag, one behaviour each: what mutation testing found unpinned.

Times and pressures are exact binary fractions / integers so the boundaries (dt == gap,
now == end of the window, a measurement exactly ``margin`` below) are exact.
"""
import numpy as np
import pytest

from bip_ros.control.limits import PressureLimiter, StallReseed
from bip_ros.control.watchdog import SafetyState, SafetySupervisor

MSG = 'stall reseed: gap_s, window_s > 0 and margin_pa >= 0 required'


@pytest.mark.parametrize('gap,margin,window', [
    (float('nan'), 10.0, 0.5), (0.0, 10.0, 0.5), (0.125, -1.0, 0.5), (0.125, 10.0, 0.0),
    (-0.125, 10.0, 0.5), (0.125, 10.0, -0.5)])
def test_stall_rule_refuses_bad_settings_with_the_exact_message(gap, margin, window):
    with pytest.raises(ValueError) as exc:
        StallReseed(gap, margin, window)
    assert str(exc.value) == MSG


def test_stall_rule_accepts_a_zero_margin_and_a_small_one():
    assert StallReseed(0.125, 0.0, 0.5).margin_pa == 0.0
    assert StallReseed(0.125, 0.5, 0.5).margin_pa == 0.5


def test_a_new_rule_has_counted_nothing():
    r = StallReseed(0.125, 10.0, 0.5)
    assert (r.gaps, r.reseeded, r.until) == (0, 0, None)


def test_a_tick_exactly_at_the_gap_opens_no_window_and_each_longer_one_counts_once():
    r = StallReseed(0.125, 10.0, 0.5)
    out, low = np.array([1000.0, 1000.0]), np.array([0.0, 1000.0])
    assert r.select(1.0, 0.125, out, low, True).tolist() == [False, False]
    assert r.gaps == 0
    assert r.select(2.0, 0.25, out, low, True).tolist() == [True, False]
    assert r.select(3.0, 0.25, out, low, True).tolist() == [True, False]
    assert r.select(4.0, 0.25, out, low, True).tolist() == [True, False]
    assert (r.gaps, r.reseeded) == (3, 3)


def test_the_window_includes_its_last_instant_and_then_closes():
    r = StallReseed(0.125, 10.0, 0.5)
    out = np.array([1000.0])
    assert r.select(1.0, 0.25, out, [900.0], True).tolist() == [True]
    assert r.select(1.5, 0.0, out, [800.0], True).tolist() == [True]      # now == end: open
    assert r.until == 1.5
    assert r.select(1.5 + 2**-10, 0.0, out, [0.0], True).tolist() == [False]
    assert r.until is None


def test_a_measurement_exactly_margin_below_selects_nothing():
    r = StallReseed(0.125, 10.0, 0.5)
    out = np.array([1000.0, 1000.0])
    mask = r.select(1.0, 0.25, out, [990.0, 989.0], True)
    assert mask.dtype == bool and mask.tolist() == [False, True]
    # again only when another margin lower than the last re-seed (989): 979 is not, 978 is
    assert r.select(1.25, 0.0, out, [979.0, 979.0], True).tolist() == [True, False]
    assert r.select(1.375, 0.0, out, [969.0, 978.0], True).tolist() == [False, True]


def test_integer_inputs_are_compared_as_pressures():
    r = StallReseed(0.125, 10, 0.5)
    mask = r.select(1.0, 0.25, [1000, 1000], [989, 995], True)
    assert mask.dtype == bool and mask.tolist() == [True, False]
    none = r.select(9.0, 0.0, [1000, 1000], [0, 0], True)
    assert none.dtype == bool and none.tolist() == [False, False]


def test_no_new_sample_or_no_measurement_selects_nothing():
    r = StallReseed(0.125, 10.0, 0.5)
    out = np.array([1000.0])
    assert r.select(1.0, 0.25, out, [0.0], False).tolist() == [False]
    assert r.select(1.125, 0.0, out, None, True).tolist() == [False]
    assert r.select(1.25, 0.0, out, [float('nan')], True).tolist() == [False]
    assert r.reseeded == 0


def _lim():
    return PressureLimiter([0.0, 0.0, 0.0], [6e5, 6e5, 6e5], [1e6] * 3, [1e5] * 3)


def test_limiter_reseed_lowers_only_the_masked_finite_muscles_within_the_limits():
    lim = _lim()
    lim.reset([3e5, 3e5, 3e5])
    out = lim.reseed([-5e4, 2e5, float('nan')], [1, 0, 1])      # int mask, clamp at min
    assert out.tolist() == [0.0, 3e5, 3e5]
    lim.reset([3e5, 3e5, 3e5])
    out = lim.reseed(np.array([7e5, 1e5, 2e5]), np.array([True, True, False]))
    assert out.tolist() == [3e5, 1e5, 3e5]                       # never raised, even to max


def test_limiter_reseed_counts_every_reseed():
    lim = _lim()
    lim.reset([3e5, 3e5, 3e5])
    lim.reseed([1e5, 1e5, 1e5], [True, True, False])
    lim.reseed([5e4, 5e4, 5e4], [True, False, False])
    assert lim.counters.reseed_hits == 3


def test_limiter_reseed_takes_any_truthy_mask():
    lim = _lim()
    lim.reset([3e5, 3e5, 3e5])
    out = lim.reseed([1e5, 2e5, 1e5], np.array([1.0, 0.0, 0.5]))
    assert out.tolist() == [1e5, 3e5, 1e5]


def _sup(ramp=1.0, rate=1e5):
    lim = PressureLimiter([0.0, 0.0], [6e5, 6e5], [rate, rate], [1e5, 1e5], max_dt_s=1.0)
    sup = SafetySupervisor(lim, reference_timeout_s=0.25, state_timeout_s=0.25,
                           ramp_time_s=ramp)
    return lim, sup


def _ok(lim, sup, ref=(3e5, 3e5)):
    lim.reset(ref)
    for t in (0.5, 1.0):
        sup.feed_reference(t)
        sup.feed_state(t)
        out, state = sup.target(np.array(ref), t)
    assert state is SafetyState.OK
    return out


def test_supervisor_reseed_restarts_the_rate_limit_clock_at_now():
    lim, sup = _sup()
    _ok(lim, sup)
    sup.reseed([1e5, 3e5], [True, False], 5.0)
    for t in (5.0, 5.125):
        sup.feed_reference(t)
        sup.feed_state(t)
    out, _ = sup.target(np.array([3e5, 3e5]), 5.125)
    # 0.125 s from the re-seed at 1e5 Pa/s: +12.5 kPa, not 4 s of it (the stall)
    assert out.tolist() == [1e5 + 12500.0, 3e5]


def test_supervisor_reseed_lowers_a_running_ramp_start():
    lim, sup = _sup(ramp=1.0, rate=4e5)
    _ok(lim, sup)
    sup.trigger_estop('test')
    sup.target(None, 1.0)                                        # ramp starts from 3e5
    sup.reseed([2e5, 4e5], [True, True], 1.0)
    out, state = sup.target(None, 1.5)                           # half-way from (2e5, 3e5)
    assert state is SafetyState.ESTOP
    assert out.tolist() == [1.5e5, 2e5]


def test_trigger_estop_vents_only_when_asked():
    lim, sup = _sup(ramp=1.0, rate=4e5)
    _ok(lim, sup)
    sup.trigger_estop('plain')
    sup.target(None, 1.0)                                        # the ramp starts here
    out, _ = sup.target(None, 1.25)
    assert out.tolist() == [3e5 - 0.25 * 2e5] * 2                # ramping, a quarter of the way
    lim2, sup2 = _sup(ramp=1.0, rate=4e5)
    _ok(lim2, sup2)
    sup2.trigger_estop('vent', vent=True)
    sup2.target(None, 1.0)
    out2, _ = sup2.target(None, 1.25)
    assert out2.tolist() == [3e5 - 0.25 * 4e5] * 2               # straight to safe at the rate


def test_a_reset_estop_clears_the_vent_and_restarts_the_state_clock():
    lim, sup = _sup(ramp=1.0, rate=4e5)
    _ok(lim, sup)
    sup.trigger_estop('vent', vent=True)
    for t in (1.5, 2.0):
        sup.feed_reference(t)
        sup.feed_state(t)
    ok, _ = sup.reset_estop(2.0)
    assert ok and sup.state_since is None and sup.state_age(2.0) == 0.0
    sup.trigger_estop('again')                                   # not vented: ramps
    out, _ = sup.target(None, 2.0)                               # ramp starts at 3e5
    assert out.tolist() == [3e5, 3e5]
    assert sup.state_since == 2.0
    out, _ = sup.target(None, 2.25)
    assert out.tolist() == [2.5e5, 2.5e5]                        # a quarter of the ramp
    assert sup.state_age(2.5) == 0.5


def test_state_age_is_zero_for_a_non_finite_now_and_counts_from_the_first_tick():
    lim, sup = _sup()
    assert sup.state_age(1.0) == 0.0
    _ok(lim, sup)
    assert sup.state_age(float('nan')) == 0.0
    assert sup.state_age(1.75) == 1.25                           # OK since the tick at 0.5


def test_a_tick_without_a_sample_at_the_last_instant_keeps_the_window_open():
    r = StallReseed(0.125, 10.0, 0.5)
    out = np.array([1000.0])
    r.select(1.0, 0.25, out, [1000.0], True)                     # opens until 1.5
    assert r.select(1.5, 0.0, out, [0.0], False).tolist() == [False]
    assert r.until == 1.5
    assert r.select(1.5, 0.0, out, [0.0], True).tolist() == [True]
