"""Staleness and SafetySupervisor: trips, bounded ramp to safe, e-stop latch, recovery."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from bip_ros.control.limits import PressureLimiter
from bip_ros.control.watchdog import SafetyState, SafetySupervisor, Staleness

DT = 0.002          # 500 Hz driver tick
N = 27
TOL = 1e-9


# ---- Staleness ------------------------------------------------------------------------------

def test_staleness_basics():
    s = Staleness(0.1)
    assert s.stale(0.0) and s.age(0.0) == math.inf           # never fed
    s.feed(1.0)
    assert not s.stale(1.0) and not s.stale(1.0999)
    assert s.stale(1.1001)
    assert s.age(1.05) == pytest.approx(0.05)
    assert s.stale(0.9)                                      # clock went back: stale
    assert s.stale(float('nan'))
    s.feed(float('nan'))                                     # ignored
    assert s.age(1.05) == pytest.approx(0.05)
    s.reset()
    assert s.stale(1.0)


@pytest.mark.parametrize('bad', [0, -1, float('nan'), float('inf'), 'x'])
def test_staleness_rejects_bad_timeout(bad):
    with pytest.raises(ValueError, match='timeout_s'):
        Staleness(bad)


# ---- supervisor helpers ---------------------------------------------------------------------

def make(rate=2e6, ramp=0.5, hold=0.0, n=N, safe=0.0, **kw):
    lo = np.zeros(n)
    hi = np.full(n, 6e5)
    lim = PressureLimiter(lo, hi, np.full(n, rate), np.full(n, safe))
    sup = SafetySupervisor(lim, reference_timeout_s=0.3, state_timeout_s=0.05, ramp_time_s=ramp,
                           recover_hold_s=hold, **kw)
    return lim, sup


class Run:
    """Drive a supervisor tick by tick, asserting the limiter invariants on every tick."""

    def __init__(self, lim, sup, t0=0.0):
        self.lim, self.sup, self.t = lim, sup, t0
        self.prev = lim.output
        self.prev_t = sup._last_now   # time of any call made before the harness took over
        self.log = []   # (t, out, state)

    def tick(self, reference, feed_ref=True, feed_state=True):
        self.t = round(self.t + DT, 9)
        if feed_ref:
            self.sup.feed_reference(self.t)
        if feed_state:
            self.sup.feed_state(self.t)
        out, state = self.sup.target(reference, self.t)
        dt = 0.0 if self.prev_t is None else min(max(self.t - self.prev_t, 0.0), self.lim.max_dt_s)
        self.prev_t = self.t
        assert np.all(out >= self.lim.min_pa) and np.all(out <= self.lim.max_pa)
        assert np.all(np.abs(out - self.prev) <= self.lim.max_rate_pa_s * dt + TOL)
        self.prev = out
        self.log.append((self.t, out, state))
        return out, state


def settle(run, ref, seconds=1.0):
    for _ in range(int(seconds / DT)):
        out, state = run.tick(ref)
    assert state is SafetyState.OK
    np.testing.assert_allclose(out, ref)
    return out


REF = np.linspace(1e5, 5e5, N)


def assert_reaches_safe_in_time(run, ramp, **stop):
    """Stop feeding (stop = feed_ref=False or feed_state=False) and check the ramp to safe."""
    safe = run.lim.safe_pa
    trip_t = None
    dist_prev = None
    for _ in range(int((ramp + 1.0) / DT)):
        out, state = run.tick(REF, **stop)
        dist = np.abs(out - safe)
        if state is not SafetyState.OK and trip_t is None:
            trip_t = run.t
        if trip_t is not None:
            assert state in (SafetyState.RAMP_TO_SAFE, SafetyState.SAFE)
            if dist_prev is not None:
                assert np.all(dist <= dist_prev + TOL), 'ramp moved away from safe'
            dist_prev = dist
            if state is SafetyState.SAFE:
                break
    assert trip_t is not None, 'never tripped'
    assert state is SafetyState.SAFE
    np.testing.assert_allclose(out, safe, atol=1e-6)
    assert run.t <= trip_t + ramp + DT + 1e-9, (run.t - trip_t)
    # it stays safe while the fault persists
    for _ in range(50):
        out, state = run.tick(REF, **stop)
        assert state is SafetyState.SAFE
        np.testing.assert_allclose(out, safe, atol=1e-6)
    return trip_t


# ---- supervisor behaviour -------------------------------------------------------------------

def test_starts_at_safe_and_follows_reference_when_fresh():
    lim, sup = make()
    assert sup.state is SafetyState.SAFE
    out, state = sup.target(REF, 0.0)                 # nothing fed yet: fault
    assert state is SafetyState.SAFE and np.all(out == 0)
    settle(Run(lim, sup), REF)


def test_stale_reference_ramps_to_safe_within_ramp_time():
    lim, sup = make(ramp=0.5)
    run = Run(lim, sup)
    settle(run, REF)
    last_feed = run.t
    trip = assert_reaches_safe_in_time(run, 0.5, feed_ref=False)
    assert last_feed + 0.3 - 1e-9 <= trip <= last_feed + 0.3 + DT + 1e-9   # detection latency
    assert any('reference stale' in f for f in sup.faults(run.t))


def test_stale_measured_pressure_ramps_to_safe_within_ramp_time():
    lim, sup = make(ramp=0.25)
    run = Run(lim, sup)
    settle(run, REF)
    assert_reaches_safe_in_time(run, 0.25, feed_state=False)
    assert any('measured pressures stale' in f for f in sup.faults(run.t))


def test_invalid_measured_pressure_does_not_count_as_fresh():
    lim, sup = make()
    assert not sup.feed_state(0.0, np.full(N, np.nan))
    assert not sup.feed_state(0.0, np.zeros(3))
    assert not sup.feed_state(0.0, ['a'] * N)
    assert sup.measured.stale(0.0)
    assert sup.feed_state(0.0, np.zeros(N))
    assert not sup.measured.stale(0.0)


def test_rate_limit_slower_than_ramp_bounds_time_to_safe():
    rate = 2e5   # Pa/s: 5e5 Pa takes 2.5 s, longer than the 0.5 s ramp
    lim, sup = make(rate=rate, ramp=0.5)
    run = Run(lim, sup)
    settle(run, REF, seconds=3.0)
    bound = sup.time_to_safe_bound_s(lim.output)
    assert bound == pytest.approx(REF.max() / rate)
    assert sup.time_to_safe_bound_s() == pytest.approx(6e5 / rate)
    trip = None
    for _ in range(int(4.0 / DT)):
        out, state = run.tick(REF, feed_ref=False)
        if state is not SafetyState.OK and trip is None:
            trip = run.t
        if state is SafetyState.SAFE:
            break
    assert state is SafetyState.SAFE
    assert run.t - trip <= bound + DT + 1e-9


def test_tracking_lost_ramps_and_recovers_without_jump():
    lim, sup = make(ramp=0.2, rate=1e6)
    run = Run(lim, sup)
    settle(run, REF)
    sup.set_tracking(False)
    for _ in range(60):
        out, state = run.tick(REF)
    assert state is SafetyState.RAMP_TO_SAFE and 'tracking lost' in sup.faults(run.t)
    mid = out.copy()
    sup.set_tracking(True)
    out, state = run.tick(REF)   # Run.tick asserts the rate limit: no jump back to REF
    assert state is SafetyState.OK
    assert np.all(np.abs(out - mid) <= 1e6 * DT + TOL) and not np.allclose(out, REF)
    settle(run, REF)


def test_recover_hold():
    lim, sup = make(ramp=0.1, hold=0.1)
    run = Run(lim, sup)
    settle(run, REF)
    for _ in range(int(0.5 / DT)):
        run.tick(REF, feed_state=False)
    assert sup.state is SafetyState.SAFE
    n_hold = 0
    while True:
        _, state = run.tick(REF)
        if state is SafetyState.OK:
            break
        n_hold += 1
    assert n_hold * DT == pytest.approx(0.1, abs=DT + 1e-9)


def test_estop_latches_refuses_reset_while_fault_and_resumes_without_jump():
    lim, sup = make(ramp=0.3, rate=2e6)
    run = Run(lim, sup)
    settle(run, REF)
    sup.trigger_estop('button')
    for _ in range(int(0.31 / DT) + 2):
        out, state = run.tick(REF)
        assert state is SafetyState.ESTOP
    np.testing.assert_allclose(out, lim.safe_pa, atol=1e-6)
    # sources fresh for a long time: still latched
    for _ in range(500):
        out, state = run.tick(REF)
        assert state is SafetyState.ESTOP
    assert sup.estop_latched and sup.estop_reason == 'button'
    # a fault persists (measured pressures stop): reset refused
    for _ in range(50):
        run.tick(REF, feed_state=False)
    ok, msg = sup.reset_estop(run.t)
    assert not ok and 'measured pressures stale' in msg
    _, state = run.tick(REF, feed_state=False)
    assert state is SafetyState.ESTOP
    # fresh again: reset works, command resumes from safe at the rate limit
    run.tick(REF)
    ok, msg = sup.reset_estop(run.t)
    assert ok and 'button' in msg and not sup.estop_latched
    out, state = run.tick(REF)
    assert state is SafetyState.OK
    np.testing.assert_allclose(out, np.minimum(REF, 2e6 * DT))
    settle(run, REF)
    assert sup.reset_estop(run.t) == (True, 'e-stop was not latched')


def test_estop_during_ramp_keeps_ramping_and_latches():
    lim, sup = make(ramp=0.4, rate=1e6)
    run = Run(lim, sup)
    settle(run, REF)
    for _ in range(int(0.35 / DT)):
        run.tick(REF, feed_ref=False)
    assert sup.state is SafetyState.RAMP_TO_SAFE
    sup.trigger_estop('operator')
    for _ in range(int(0.5 / DT)):
        out, state = run.tick(REF)
        assert state is SafetyState.ESTOP
    np.testing.assert_allclose(out, 0.0, atol=1e-6)


def test_overpressure_latches_estop():
    lim, sup = make(ramp=0.2, overpressure_pa=5.5e5)
    run = Run(lim, sup)
    settle(run, REF)
    p = REF.copy()
    p[3] = 5.6e5
    sup.feed_state(run.t, p)
    out, state = run.tick(REF, feed_state=False)
    assert state is SafetyState.ESTOP and 'overpressure' in sup.estop_reason
    ok, msg = sup.reset_estop(run.t)
    assert not ok and 'overpressure' in msg
    sup.feed_state(run.t, REF)
    assert sup.reset_estop(run.t)[0]


def test_nonfinite_or_backward_time_does_not_move_command():
    lim, sup = make()
    run = Run(lim, sup)
    out0 = settle(run, REF)
    out, _ = sup.target(np.zeros(N), float('nan'))
    np.testing.assert_array_equal(out, out0)
    out, _ = sup.target(np.zeros(N), run.t - 1.0)       # clock went back
    np.testing.assert_array_equal(out, out0)


def test_clock_jump_back_during_ramp_never_moves_away_from_safe():
    lim, sup = make(ramp=0.5)
    run = Run(lim, sup)
    settle(run, REF)
    for _ in range(int(0.45 / DT)):
        run.tick(REF, feed_ref=False)                 # trip at ~1.3 s, ramping
    assert sup.state is SafetyState.RAMP_TO_SAFE
    dist = np.abs(run.prev - lim.safe_pa)
    run.t -= 10.0                                     # clock jumps back 10 s
    for _ in range(int(0.6 / DT)):
        out, state = run.tick(REF, feed_ref=False)    # reference still missing
        new = np.abs(out - lim.safe_pa)
        assert np.all(new <= dist + TOL)
        dist = new
    assert state is SafetyState.SAFE


@pytest.mark.parametrize('kw, match', [
    (dict(ramp_time_s=0.0), 'ramp_time_s'), (dict(ramp_time_s=float('nan')), 'ramp_time_s'),
    (dict(recover_hold_s=-1.0), 'recover_hold_s'), (dict(reference_timeout_s=0), 'timeout_s'),
    (dict(overpressure_pa=float('inf')), 'overpressure_pa'),
])
def test_supervisor_rejects_bad_config(kw, match):
    lim = PressureLimiter(np.zeros(2), np.ones(2), np.ones(2), np.zeros(2))
    args = dict(reference_timeout_s=0.3, state_timeout_s=0.05, ramp_time_s=0.5)
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        SafetySupervisor(lim, **args)


# ---- property test: random event streams ----------------------------------------------------

event = st.tuples(
    st.sampled_from(['ref', 'state', 'both', 'none', 'estop', 'reset', 'track_off', 'track_on']),
    st.one_of(st.floats(-0.01, 0.05), st.sampled_from([0.0, DT, 1.0, -0.5, math.nan])),   # time step
    st.sampled_from([None, 'good', 'nan', 'huge', 'neg', 'short']),
)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2 ** 16), events=st.lists(event, min_size=30, max_size=80))
def test_property_supervisor_never_violates_limits(seed, events):
    rng = np.random.default_rng(seed)
    n = 5
    lo = rng.uniform(0, 1e5, n)
    hi = lo + rng.uniform(1e4, 5e5, n)
    safe = lo + rng.uniform(0, 1, n) * (hi - lo)
    rate = rng.uniform(1e5, 3e6, n)
    lim = PressureLimiter(lo, hi, rate, safe)
    sup = SafetySupervisor(lim, 0.3, 0.05, float(rng.uniform(0.05, 1.0)))
    refs = {None: None, 'good': rng.uniform(lo, hi), 'nan': np.full(n, np.nan),
            'huge': np.full(n, 1e300), 'neg': np.full(n, -1e9), 'short': np.zeros(2)}
    t, last_t, prev = 0.0, None, lim.output
    for kind, step, ref in events:
        t = t + step if math.isfinite(step) else t
        now = t if math.isfinite(step) else math.nan
        if kind in ('ref', 'both'):
            sup.feed_reference(now)
        if kind in ('state', 'both'):
            sup.feed_state(now)
        if kind == 'estop':
            sup.trigger_estop()
        if kind == 'reset':
            ok, msg = sup.reset_estop(now)
            assert isinstance(ok, bool) and isinstance(msg, str)
        if kind in ('track_off', 'track_on'):
            sup.set_tracking(kind == 'track_on')
        was_latched = sup.estop_latched
        out, state = sup.target(refs[ref], now)
        dt = 0.0
        if math.isfinite(now):
            if last_t is not None:
                dt = min(max(now - last_t, 0.0), lim.max_dt_s)
            last_t = now
        assert np.all(np.isfinite(out)) and np.all(out >= lo) and np.all(out <= hi)
        assert np.all(np.abs(out - prev) <= rate * dt + TOL)
        assert (state is SafetyState.ESTOP) == was_latched
        if state is SafetyState.OK:
            assert not sup.faults(now)
        prev = out
