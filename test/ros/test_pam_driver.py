"""pam_driver in-process (internal and sim backends): tracking, time to safe, e-stop latch,
hostile inputs dropped and counted, limits never violated."""
from __future__ import annotations

import contextlib
import math
import threading
import time

import numpy as np
import pytest

from driver_harness import ReferenceFeed, driver_overrides
from node_harness import FaultSummary, NodeRig, call, spin
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from bip_ros.control.watchdog import SafetyState
from bip_ros.ros.convert import joint_state, now_sec, sec_to_stamp
from bip_ros.ros.qos import RELIABLE_QOS, SENSOR_QOS
from bip_ros.ros.nodes.pam_driver import PamDriver

SUMMARY = FaultSummary()


@pytest.fixture(scope='module', autouse=True)
def ros(ros_context):
    yield
    SUMMARY.print_table('pam_driver')


class Rig(ReferenceFeed, NodeRig):
    """A driver, a test node publishing /pam/reference (and /pam/sensor for backend sim),
    and a record of every tick (target, valve command) taken from the control thread."""

    def __init__(self, backend='internal', **params):
        if backend == 'sim':    # the test's /pam/sensor is a constant: a frozen sensor, which
            params.setdefault('plant_check', 'off')  # the plant check would rightly trip on
        self.driver = PamDriver(parameter_overrides=driver_overrides(backend=backend, **params))
        super().__init__(name='pam_driver_test')
        self.m = self.driver.muscles
        self.ref_pub = self.node.create_publisher(JointState, '/pam/reference', RELIABLE_QOS)
        self.sensor_pub = self.node.create_publisher(JointState, '/pam/sensor', SENSOR_QOS)
        with sensor_feed(self) if backend == 'sim' else contextlib.nullcontext():
            self.add(self.driver)        # brought up: configure checks the sensors deliver
        self.states = []
        self.node.create_subscription(JointState, '/pam/state',
                                      lambda msg: self.states.append(
                                          (time.monotonic(), np.array(msg.position))),
                                      SENSOR_QOS)
        self.ticks = []
        self._lock = threading.Lock()
        self.driver.tick_hook = self._hook

    def _hook(self, now, target, cmd, state):
        with self._lock:
            self.ticks.append((now, target.copy(), cmd.copy(), state))

    def ref_msg(self, values, names=None, stamp=None):
        t = now_sec(self.node) if stamp is None else stamp
        return joint_state(self.m.names if names is None else names, values,
                                  sec_to_stamp(t))

    def stall_allowance(self, t0, t1):
        """Seconds by which loop periods above the limiter's max_dt_s stretched [t0, t1]
        (docs/SAFETY.md: a slow tick moves the command less, never more)."""
        with self._lock:
            ts = [t for t, *_ in self.ticks if t0 <= t <= t1 + 0.1]
        return float(sum(max(0.0, b - a - self.driver.limiter.max_dt_s)
                         for a, b in zip(ts, ts[1:])))

    def violations(self):
        """Ticks whose valve command or target leaves the limits or whose target moves faster
        than the rate limit allows over that tick (the limiter's own dt cap included)."""
        d, lim = self.driver, self.driver.limiter
        bad = 0
        with self._lock:
            ticks = list(self.ticks)
        for i, (now, tgt, cmd, _) in enumerate(ticks):
            if np.any(cmd < d.valve_lo - 1e-6) or np.any(cmd > d.valve_hi + 1e-6) or \
                    not np.all(np.isfinite(cmd)):
                bad += 1
            if np.any(tgt < lim.min_pa - 1e-6) or np.any(tgt > lim.max_pa + 1e-6):
                bad += 1
            if i:
                dt = min(max(now - ticks[i - 1][0], 0.0), lim.max_dt_s)
                if np.any(np.abs(tgt - ticks[i - 1][1]) > lim.max_rate_pa_s * dt + 1e-3):
                    bad += 1
        return bad


class sensor_feed:
    """Publish ``values`` (default: rest) on /pam/sensor at 200 Hz from a thread while in the
    ``with`` block: the driver's configure waits for a valid measurement, as it waits for
    sim_plant in the graph."""

    def __init__(self, rig, values=None):
        self.rig = rig
        self.values = rig.m.rest_pa if values is None else values
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        while not self._stop.wait(0.005):
            self.rig.sensor_pub.publish(self.rig.ref_msg(self.values))

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(1.0)


@pytest.fixture
def rig(request, make_rig):
    return make_rig(cls=Rig, **getattr(request, 'param', {}))


def test_measured_pressures_follow_a_step_reference(rig):
    m = rig.m
    assert rig.follow_until_ok(m.rest_pa)
    step = np.minimum(m.rest_pa + 150000.0, m.max_pa)
    rig.publish_refs(step, 2.0)
    # a CPU stall on a loaded machine (load > cores) may trip a watchdog for a moment: then the
    # command ramps, recovers at the rate limit and settles again; give it that time
    if rig.driver.supervisor.state is not SafetyState.OK or rig.driver.loop.stats.overruns:
        assert rig.follow_until_ok(step)
        rig.publish_refs(step, 1.5)
    t_end = rig.states[-1][0]
    meas = np.median([p for t, p in rig.states if t > t_end - 0.5], axis=0)
    err = np.abs(meas - step)
    print(f'\nstep {150e3:.0f} Pa: max |median error| over the last 0.5 s of 2 s '
          f'{err.max():.0f} Pa; loop {rig.driver.loop.stats.summary()}')
    assert err.max() < 5000.0                      # sensor noise 800 Pa std, hysteresis 2 kPa
    assert rig.violations() == 0
    # /pam/state arrives at about state_rate_hz (100 Hz)
    t = np.array([s[0] for s in rig.states if s[0] > rig.states[-1][0] - 1.0])
    assert 30 <= t.size <= 110     # nominal 100; fewer when the loaded machine stalls


def test_stale_reference_ramps_to_safe_within_the_bound(rig):
    m, d = rig.m, rig.driver
    assert rig.follow_until_ok(m.rest_pa)
    high = m.max_pa.copy()          # worst case: every muscle at its maximum
    rig.publish_refs(high, 1.0)
    end = time.monotonic() + 4.0
    while not (d.supervisor.state is SafetyState.OK and d.last_target is not None
               and np.allclose(d.last_target, high, atol=1.0)) and time.monotonic() < end:
        rig.publish_refs(high, 0.1)
    assert np.allclose(d.last_target, high, atol=1.0)
    last_ref = d.supervisor.reference._last
    bound = d.time_to_safe_bound_s()
    spin(rig.ex, bound + 1.0)
    with rig._lock:
        safe_t = next((now for now, tgt, _, st in rig.ticks
                       if now > last_ref and np.allclose(tgt, m.rest_pa, atol=1.0)), None)
    assert safe_t is not None, 'never reached the safe pressure'
    measured = safe_t - last_ref
    # the bound counts two nominal ticks (detection, arrival); on a loaded machine those two
    # ticks may be late: allow the longest measured gap instead, plus any stretch beyond max_dt_s
    with rig._lock:
        ts = [t for t, *_ in rig.ticks if last_ref <= t <= safe_t]
    gap = max((b - a for a, b in zip(ts, ts[1:])), default=0.0)
    stall = rig.stall_allowance(last_ref, safe_t) + 2 * max(0.0, gap - 1.0 / d.p['rate_hz'])
    print(f'\ntime from last reference to safe: {measured:.3f} s (bound {bound:.3f} s: timeout '
          f'{d.supervisor.reference.timeout_s} s + ramp {d.supervisor.time_to_safe_bound_s():.3f}'
          f' s + 2 ticks; late ticks added {stall:.3f} s, longest gap {gap * 1e3:.1f} ms)')
    assert measured <= bound + stall
    assert d.supervisor.state is SafetyState.SAFE
    assert rig.violations() == 0


def test_estop_latches_and_reset_is_refused_while_the_reference_is_stale(rig, tmp_path,
                                                                         monkeypatch):
    from bip_ros.control.operator import write_token
    monkeypatch.setenv('XDG_RUNTIME_DIR', str(tmp_path))     # the operator token's home
    m, d = rig.m, rig.driver
    estop = rig.node.create_client(Trigger, '/pam_driver/estop')
    reset = rig.node.create_client(Trigger, '/pam_driver/reset_estop')
    assert rig.follow_until_ok(m.rest_pa)
    assert call(rig.ex, estop, Trigger.Request()).success
    rig.publish_refs(m.rest_pa, 0.5)
    assert d.supervisor.state is SafetyState.ESTOP       # latched although all is fresh
    spin(rig.ex, 0.6)                                    # reference now stale
    write_token(d.token_path())                          # the operator asks (docs/SAFETY.md)
    res = call(rig.ex, reset, Trigger.Request())
    print(f'\nreset while stale: success={res.success} message={res.message!r}')
    assert not res.success and 'reference stale' in res.message
    assert d.supervisor.state is SafetyState.ESTOP
    for _ in range(5):              # a stall of the publishing thread may age the reference
        rig.publish_refs(m.rest_pa, 0.4)
        write_token(d.token_path())
        res = call(rig.ex, reset, Trigger.Request())
        if res.success:
            break
    assert res.success, res.message
    assert rig.follow_until_ok(m.rest_pa, timeout=3.0)


@pytest.mark.parametrize('rig', [{'backend': 'sim'}], indirect=True)
def test_bad_inputs_on_reference_and_sensor_are_dropped_and_counted(rig):
    m, d = rig.m, rig.driver
    names = list(m.names)
    good = m.rest_pa

    def sensor(values, names_=None, stamp=None):
        return rig.ref_msg(values, names_, stamp)

    def feed_sensor(seconds):
        end = time.monotonic() + seconds
        nxt = time.monotonic()
        k = 0
        while time.monotonic() < end:
            if time.monotonic() >= nxt:
                rig.sensor_pub.publish(sensor(good))
                nxt += 0.004
                k += 1
                if k % 25 == 0:
                    rig.ref_pub.publish(rig.ref_msg(good))
            rig.ex.spin_once(timeout_sec=0.001)

    feed_sensor(0.8)
    now = now_sec(rig.node)
    nan, inf, high = good.copy(), good.copy(), good.copy()
    nan[3], inf[5], high[0] = math.nan, math.inf, m.max_pa[0] + 1.0
    cases = {
        'nonfinite': [rig.ref_msg(nan), rig.ref_msg(inf)],
        'range': [rig.ref_msg(high), rig.ref_msg(-good)],
        'length': [joint_state(names, good[:-1], sec_to_stamp(now))],
        'unknown': [rig.ref_msg(good, names[:-1] + ['elbow_motor'])],
        'duplicate': [rig.ref_msg(good, names[:-1] + [names[0]])],
        'future': [rig.ref_msg(good, stamp=now + 5.0)],
        'stale': [rig.ref_msg(good, stamp=now - 5.0)],
    }
    injected = 0
    base = d.drops.counts
    for reason, msgs in cases.items():
        for msg in msgs:
            rig.ref_pub.publish(msg)
            rig.sensor_pub.publish(msg)
            injected += 2
            spin(rig.ex, 0.02)
    feed_sensor(0.3)
    counts = d.drops.counts
    for reason in cases:
        for topic in ('/pam/reference', '/pam/sensor'):
            key = f'{topic}:{reason}'
            assert counts.get(key, 0) - base.get(key, 0) >= 1, (key, counts)
    # out of order: an older stamp after a newer accepted one
    t1 = now_sec(rig.node)
    rig.ref_pub.publish(rig.ref_msg(good, stamp=t1))
    spin(rig.ex, 0.05)
    rig.ref_pub.publish(rig.ref_msg(good, stamp=t1 - 0.01))
    injected += 1
    spin(rig.ex, 0.05)
    assert d.drops.counts.get('/pam/reference:out_of_order', 0) >= 1
    # flood at >= 10x the reference rate (bursts of 10 every 10 ms) is cut by the rate guard
    guard = d.reference_input.guard
    before_flood, before_ok = d.drops.counts.get('/pam/reference:flood', 0), guard.allowed
    t0 = time.monotonic()
    n_flood = 0
    while time.monotonic() < t0 + 1.0:
        for _ in range(10):
            rig.ref_pub.publish(rig.ref_msg(good))
        rig.sensor_pub.publish(sensor(good))
        n_flood += 10
        spin(rig.ex, 0.01)
    spin(rig.ex, 0.2)
    elapsed = time.monotonic() - t0
    injected += n_flood
    flood = d.drops.counts.get('/pam/reference:flood', 0) - before_flood
    passed = guard.allowed - before_ok
    print(f'\nflood: {n_flood} references in {elapsed:.2f} s ({n_flood / elapsed:.0f} Hz), '
          f'{passed} passed the rate guard, {flood} dropped; drops {d.drops.counts}')
    assert flood > 0
    assert passed <= d.p['reference_max_rate_hz'] * elapsed + 5 + 1   # rate + burst
    assert d.loop.stats.errors == 0 and d.loop.running
    viol = rig.violations()
    SUMMARY.add('driver: bad /pam/reference + /pam/sensor', injected,
                d.drops.total - sum(base.values()), crashes=int(not d.loop.running), violations=viol)
    assert viol == 0


@pytest.mark.parametrize('rig', [{'reference_max_rate_hz': 10000.0,
                                  'reference_max_age_s': 100.0}], indirect=True)
def test_adversarial_reference_stream_never_breaks_the_limits(rig, monkeypatch):
    """A seeded stream of 2400 hostile references, fed straight into the subscription callback
    while the 500 Hz loop runs: no valve command or target outside the limits, no rate above.

    A NaN stamp cannot be written into a ``builtin_interfaces/Time``; the driver's converted
    stamp is made NaN for those messages instead (``stamp_to_sec`` patched), and each must be
    dropped as ``nonfinite`` unless the rate guard dropped it first."""
    import bip_ros.ros.nodes.pam_driver as driver_module
    m, d = rig.m, rig.driver
    nan_sent = nan_dropped = 0
    rng = np.random.default_rng(20240611)
    names = list(m.names)
    rig.publish_refs(m.rest_pa, 0.8)
    n_msgs, crashes = 2400, 0
    t_base = now_sec(rig.node)
    for k in range(n_msgs):
        kind = rng.integers(0, 10)
        vals = rng.uniform(m.min_pa, m.max_pa)          # valid but jumping: rate limit works
        nm = list(names)
        stamp = now_sec(rig.node)
        if kind == 1:
            vals[rng.integers(0, m.n)] = rng.choice([math.nan, math.inf, -math.inf])
        elif kind == 2:
            vals = vals * rng.choice([-1.0, 10.0, 1e9])
        elif kind == 3:
            vals = vals[: rng.integers(0, m.n)]
        elif kind == 4:
            perm = rng.permutation(m.n)
            nm = [names[i] for i in perm]
            vals = vals[perm]                               # valid, reordered
        elif kind == 5:
            nm[rng.integers(0, m.n)] = 'no_such_muscle'
        elif kind == 6:
            stamp = stamp + rng.choice([-1e6, 1e6, math.nan, 3600.0])
        elif kind == 7:
            stamp = t_base - 1.0                            # out of order
        nan_stamp = math.isnan(stamp)
        msg = joint_state(nm, np.asarray(vals), sec_to_stamp(0.0 if nan_stamp else max(stamp, 0.0)))
        before = d.drops.counts
        try:
            if nan_stamp:
                with monkeypatch.context() as mp:
                    mp.setattr(driver_module, 'stamp_to_sec', lambda stamp: math.nan)
                    d.reference_input(msg)
            else:
                d.reference_input(msg)
        except Exception:  # noqa: BLE001
            crashes += 1
        if nan_stamp:
            after = d.drops.counts
            grew = {k for k in after if after[k] > before.get(k, 0)}
            nan_sent += 1
            nan_dropped += grew == {'/pam/reference:nonfinite'}
            # valid values and names: dropped for the stamp, or by the rate guard before it
            assert grew in ({'/pam/reference:nonfinite'}, {'/pam/reference:flood'}), grew
        if k % 8 == 0:
            rig.ex.spin_once(timeout_sec=0.0)
            time.sleep(0.002)
    spin(rig.ex, 0.3)
    viol = rig.violations()
    c = d.limiter.counters
    print(f'\nadversarial stream: {n_msgs} messages, {len(rig.ticks)} ticks checked, '
          f'rate_hits {c.rate_hits}, clamp_hits {c.clamp_hits}, drops {d.drops.total}')
    SUMMARY.add('driver: seeded adversarial /pam/reference', n_msgs, d.drops.total, crashes, viol)
    assert crashes == 0 and d.loop.stats.errors == 0
    assert viol == 0
    assert c.rate_hits > 0                  # the stream did push against the rate limit
    assert len(rig.ticks) > 500
    assert nan_sent > 0 and nan_dropped > 0, (nan_sent, nan_dropped)


def test_close_ramps_to_safe_then_vents_and_stops_commands():
    r = Rig()
    try:
        m, d = r.m, r.driver
        assert r.follow_until_ok(m.rest_pa)
        high = np.minimum(m.rest_pa + 200000.0, m.max_pa)
        r.publish_refs(high, 1.0)
        t0 = time.monotonic()
        d.close()
        took = time.monotonic() - t0
        n_after = d.valve_commands_sent
        time.sleep(0.1)
        print(f'\nclose(): ramp to safe in {took:.3f} s (shutdown_timeout_s '
              f'{d.p["shutdown_timeout_s"]})')
        assert np.allclose(d.limiter.output, m.rest_pa, atol=1.0)
        assert np.allclose(d.last_valve_command, m.rest_pa, atol=60000.0)
        assert d.valve_io.vented and d.valve_io.closed
        assert d.valve_commands_sent == n_after and not d.loop.running
        assert took <= d.p['shutdown_timeout_s'] + 0.1
    finally:
        r.close()
