"""Staleness / SafetySupervisor behaviours that mutation testing found unchecked: one each.

Times are exact binary fractions so boundaries (age == timeout, frac == 0.5) are exact.
"""
import numpy as np
import pytest

from bip_ros.control.limits import PressureLimiter
from bip_ros.control.watchdog import SafetyState, SafetySupervisor, Staleness

SAFE = 100000.0


def make(hold=0.0, ramp=1.0, rate=1e9, **kw):
    """Two muscles, [0, 6e5] Pa, safe 1e5 Pa, fast rate limit, ref 0.25 s / state 0.125 s timeouts."""
    lim = PressureLimiter([0.0, 0.0], [6e5, 6e5], [rate, rate], [SAFE, SAFE], max_dt_s=1.0)
    sup = SafetySupervisor(lim, reference_timeout_s=0.25, state_timeout_s=0.125, ramp_time_s=ramp,
                           recover_hold_s=hold, **kw)
    return lim, sup


def fresh(sup, t):
    sup.feed_reference(t)
    sup.feed_state(t)


def go_ok(lim, sup, t=1.0, ref=(2e5, 2e5)):
    """Feed everything and tick at ``t - 0.5`` and ``t``: OK, at ``ref``."""
    for now in (t - 0.5, t):
        fresh(sup, now)
        out, state = sup.target(np.array(ref), now)
    assert state is SafetyState.OK
    np.testing.assert_array_equal(out, ref)
    return out


def test_age_equal_to_the_timeout_is_still_fresh():
    s = Staleness(0.5)
    s.feed(1.0)
    assert not s.stale(1.5) and s.stale(1.5 + 2 ** -20)


def test_defaults_recover_at_once_and_latch_with_reason_e_stop():
    lim = PressureLimiter([0.0], [1.0], [1.0], [0.0])
    sup = SafetySupervisor(lim, 0.1, 0.1, 1.0)
    assert sup.recover_hold_s == 0.0 and sup.overpressure_pa is None
    sup.trigger_estop()
    assert sup.estop_reason == 'e-stop'


def test_non_finite_overpressure_message():
    with pytest.raises(ValueError, match='^overpressure_pa must be finite$'):
        make(overpressure_pa=[1e6, np.nan])


def test_pressure_equal_to_the_ceiling_does_not_trip():
    _, sup = make(overpressure_pa=3e5)
    assert sup.feed_state(0.0, [3e5, 3e5])
    assert not sup.estop_latched
    sup.feed_state(0.0, [3e5, 3e5 + 1.0])
    assert sup.estop_reason == 'overpressure at muscle indices [1]'
    assert 'overpressure' in sup.faults(0.0)


def test_fault_messages_give_ages_and_timeouts():
    _, sup = make()
    sup.feed_reference(1.0)
    sup.feed_state(1.0)
    sup.set_tracking(False)
    sup.trigger_estop('button')
    assert sup.faults(1.5) == ['e-stop latched (button)',
                               'reference stale (age 0.500 s > 0.25 s)',
                               'measured pressures stale (age 0.500 s > 0.125 s)',
                               'tracking lost']


def test_reset_estop_lists_every_fault_that_blocks_it():
    _, sup = make()
    sup.trigger_estop()
    ok, msg = sup.reset_estop(1.0)
    assert not ok
    assert msg == ('cannot reset e-stop: reference stale (age inf s > 0.25 s); '
                   'measured pressures stale (age inf s > 0.125 s)')


@pytest.mark.parametrize('offset, state', [(0.0, SafetyState.SAFE), (5e-7, SafetyState.SAFE),
                                           (0.5, SafetyState.RAMP_TO_SAFE)])
def test_state_after_an_estop_release_depends_on_the_output(offset, state):
    lim, sup = make()
    lim.reset([SAFE + offset, SAFE])
    sup.trigger_estop()
    fresh(sup, 1.0)
    ok, _ = sup.reset_estop(1.0)
    assert ok and sup.state is state


def test_time_to_safe_bound_uses_the_distance_to_safe():
    lim = PressureLimiter([1e4, 0.0], [5e5, 3e5], [1e5, 1e5], [2e4, 2.5e5])
    sup = SafetySupervisor(lim, 0.1, 0.1, ramp_time_s=0.5)
    assert sup.time_to_safe_bound_s() == pytest.approx(4.8)          # (5e5 - 2e4) / 1e5
    lim2 = PressureLimiter([1e5], [3e5], [1e5], [2.5e5])
    assert SafetySupervisor(lim2, 0.1, 0.1, 0.5).time_to_safe_bound_s() == pytest.approx(1.5)
    assert sup.time_to_safe_bound_s([3e5, 2.5e5]) == pytest.approx(2.8)


def test_no_reference_in_ok_holds_without_a_shape_hit():
    lim, sup = make()
    out = go_ok(lim, sup)
    fresh(sup, 1.5)
    held, state = sup.target(None, 1.5)
    assert state is SafetyState.OK
    np.testing.assert_array_equal(held, out)
    assert lim.counters.shape_hits == 0


def test_during_the_recovery_hold_the_command_stays_safe():
    lim, sup = make(hold=0.5)
    fresh(sup, 0.0)
    out, state = sup.target(np.array([4e5, 4e5]), 0.0)        # start: SAFE, hold running
    for t in (0.125, 0.25):
        fresh(sup, t)
        out, state = sup.target(np.array([4e5, 4e5]), t)
        assert state is SafetyState.SAFE
        np.testing.assert_array_equal(out, [SAFE, SAFE])
    fresh(sup, 0.5)
    out, state = sup.target(np.array([4e5, 4e5]), 0.5)
    assert state is SafetyState.OK


def test_the_ramp_to_safe_is_linear_in_time():
    lim, sup = make(ramp=1.0)
    go_ok(lim, sup, t=1.0, ref=(3e5, 2e5))
    sup.set_tracking(False)
    fresh(sup, 1.0)
    out, state = sup.target(None, 1.0)                            # trip: ramp from here
    np.testing.assert_array_equal(out, [3e5, 2e5])
    fresh(sup, 1.5)
    out, state = sup.target(None, 1.5)
    np.testing.assert_allclose(out, [2e5, 1.5e5], rtol=1e-12)
    assert state is SafetyState.RAMP_TO_SAFE
    fresh(sup, 2.0)
    out, state = sup.target(None, 2.0)
    np.testing.assert_array_equal(out, [SAFE, SAFE])
    assert state is SafetyState.SAFE


@pytest.mark.parametrize('offset, state', [(1.0, SafetyState.RAMP_TO_SAFE),
                                           (1e-6, SafetyState.SAFE)])
def test_the_ramp_reports_safe_only_within_a_micro_pascal(offset, state):
    lim, sup = make(ramp=1.0)
    lim.reset([SAFE + offset, SAFE])
    sup.set_tracking(False)
    fresh(sup, 1.0)
    sup.target(None, 1.0)
    fresh(sup, 1.5)
    out, got = sup.target(None, 1.5)                               # halfway: offset / 2 left
    assert out[0] == pytest.approx(SAFE + offset / 2, abs=1e-9)
    assert got is state


def test_ramp_restarts_from_where_it_is_when_the_clock_goes_back():
    lim, sup = make(ramp=1.0)
    go_ok(lim, sup, t=10.0, ref=(3e5, 3e5))
    sup.set_tracking(False)
    for t in (10.0, 10.5):                          # trip at 10, halfway at 10.5: 2e5
        fresh(sup, t)
        out, state = sup.target(None, t)
    np.testing.assert_allclose(out, [2e5, 2e5], rtol=1e-12)
    fresh(sup, 9.5)                                 # the clock jumps back before the trip
    out, state = sup.target(None, 9.5)
    np.testing.assert_allclose(out, [2e5, 2e5], rtol=1e-12)
    fresh(sup, 10.0)                                # the new ramp runs from 9.5, from 2e5
    out, state = sup.target(None, 10.0)
    np.testing.assert_allclose(out, [1.5e5, 1.5e5], rtol=1e-12)
    for t in (10.25, 10.5):
        fresh(sup, t)
        out, state = sup.target(None, t)
    assert state is SafetyState.SAFE
    np.testing.assert_array_equal(out, [SAFE, SAFE])


def test_first_tick_without_a_finite_time_holds_and_ramps_later():
    lim, sup = make()
    out, state = sup.target(None, float('nan'))
    np.testing.assert_array_equal(out, [SAFE, SAFE])
    assert state is SafetyState.SAFE
