"""PressureLimiter / clamp_valve: construction, behaviour, and property tests on hostile streams."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra import numpy as hnp

from bip_ros.control.limits import PressureLimiter, clamp_valve

N = 27
TOL = 1e-9
MESSAGES = {'hypothesis': 0, 'seeded': 0}  # messages injected, printed when the module ends
SEEDED_STEPS = 4000


def make_limits(seed, n=N):
    rng = np.random.default_rng(seed)
    lo = rng.uniform(-2e4, 5e4, n)                 # Pa; some negative (vacuum side) on purpose
    hi = lo + rng.uniform(1e3, 6e5, n)
    safe = lo + rng.uniform(0, 1, n) * (hi - lo)
    rate = rng.uniform(1e4, 2e6, n)                # Pa/s
    return lo, hi, rate, safe


def dt_used(dt, max_dt):
    """Independent re-statement of the documented dt rule (not the limiter's own helper)."""
    try:
        d = float(dt)
    except (TypeError, ValueError, OverflowError):
        return 0.0
    if not math.isfinite(d) or d <= 0:
        return 0.0
    return min(d, max_dt)


def check_step(lim, lo, hi, rate, prev, out, dt):
    assert out.shape == (lim.n,)
    assert np.all(np.isfinite(out))
    assert np.all(out >= lo), 'below min'
    assert np.all(out <= hi), 'above max'
    assert np.all(np.abs(out - prev) <= rate * dt_used(dt, lim.max_dt_s) + TOL), 'rate exceeded'


# ---- construction ---------------------------------------------------------------------------

@pytest.mark.parametrize('args, match', [
    (([0, 0], [1, 1, 1], [1, 1], [0, 0]), 'expected 3 values'),
    (([0, 2], [1, 1], [1, 1], [0, 1]), 'min_pa > max_pa'),
    (([0, 0], [1, 1], [1, 1], [0, 2]), 'safe_pa outside'),
    (([0, 0], [1, 1], [1, 0], [0, 0]), 'max_rate_pa_s must be > 0'),
    (([0, 0], [1, 1], [1, -1], [0, 0]), 'max_rate_pa_s must be > 0'),
    (([0, np.nan], [1, 1], [1, 1], [0, 0]), 'min_pa: non-finite'),
    (([0, 0], [1, np.inf], [1, 1], [0, 0]), 'max_pa: non-finite'),
    (([], [], [], []), 'non-empty'),
    ((['a', 0], [1, 1], [1, 1], [0, 0]), 'min_pa: not numeric'),
    (([[0, 0]], [[1, 1]], [[1, 1]], [[0, 0]]), '1-D'),
])
def test_construction_rejects(args, match):
    with pytest.raises(ValueError, match=match):
        PressureLimiter(*args)


def test_construction_rejects_bad_max_dt():
    with pytest.raises(ValueError, match='max_dt_s'):
        PressureLimiter([0], [1], [1], [0], max_dt_s=0)


def test_scalar_broadcast_and_initial_output_is_safe():
    lim = PressureLimiter(0.0, np.full(4, 5e5), 1e5, 1e4)
    assert lim.n == 4
    np.testing.assert_array_equal(lim.output, np.full(4, 1e4))


# ---- behaviour ------------------------------------------------------------------------------

def simple(n=3, rate=1e5):
    return PressureLimiter(np.zeros(n), np.full(n, 4e5), np.full(n, rate), np.zeros(n))


def test_clamps_and_counts():
    lim = simple(rate=1e9)
    out = lim.apply([5e5, -1.0, 2e5], 0.01)
    np.testing.assert_allclose(out, [4e5, 0.0, 2e5])
    assert lim.clamp_hits == 2 and lim.rate_hits == 0


def test_rate_limited_and_counts():
    lim = simple(rate=1e5)
    out = lim.apply([4e5, 1e3, 0.0], 0.002)      # step allowed 200 Pa
    np.testing.assert_allclose(out, [200.0, 200.0, 0.0])
    assert lim.rate_hits == 2
    out = lim.apply([4e5, 1e3, 0.0], 0.002)
    np.testing.assert_allclose(out, [400.0, 400.0, 0.0])


def test_converges_to_finite_in_range_target():
    lim = simple(rate=1e5)
    for _ in range(3000):
        out = lim.apply([3e5, 1e5, 5e4], 0.002)
    np.testing.assert_allclose(out, [3e5, 1e5, 5e4])


def test_nonfinite_entries_hold_previous_and_are_counted():
    lim = simple(rate=1e9)
    lim.apply([1e5, 1e5, 1e5], 0.01)
    out = lim.apply([np.nan, np.inf, 2e5], 0.01)
    np.testing.assert_allclose(out, [1e5, 1e5, 2e5])
    assert lim.nonfinite_hits == 2


@pytest.mark.parametrize('dt', [0.0, -0.01, np.nan, np.inf, -np.inf, None, 'x'])
def test_bad_dt_allows_no_change(dt):
    lim = simple(rate=1e9)
    out = lim.apply([4e5, 4e5, 4e5], dt)
    np.testing.assert_array_equal(out, np.zeros(3))
    assert lim.counters.dt_hits == 1


def test_huge_dt_is_capped():
    lim = simple(rate=1e5)
    out = lim.apply([4e5] * 3, 1e6)
    np.testing.assert_allclose(out, np.full(3, 1e5 * lim.max_dt_s))
    assert lim.counters.dt_hits == 1


@pytest.mark.parametrize('bad', [[1.0, 2.0], np.zeros(4), None, 'abc', [[1, 2, 3], [4, 5, 6]],
                                 [10 ** 400, 0, 0], {'a': 1}])
def test_wrong_shape_or_type_holds_everything(bad):
    lim = simple(rate=1e9)
    lim.apply([1e5, 2e5, 3e5], 1.0)
    before = lim.output
    out = lim.apply(bad, 0.01)
    np.testing.assert_array_equal(out, before)
    assert lim.counters.shape_hits == 1


def test_reset():
    lim = simple()
    np.testing.assert_allclose(lim.reset([1e5, 5e5, -3.0]), [1e5, 4e5, 0.0])
    np.testing.assert_array_equal(lim.reset(), np.zeros(3))
    with pytest.raises(ValueError, match='non-finite'):
        lim.reset([np.nan, 0, 0])
    with pytest.raises(ValueError, match='expected 3'):
        lim.reset([0, 0])


def test_output_is_a_copy_and_limits_readonly():
    lim = simple()
    o = lim.output
    o[:] = 1e9
    assert np.all(lim.output == 0)
    with pytest.raises(ValueError):
        lim.max_pa[0] = 1e9


def test_clamp_valve():
    np.testing.assert_array_equal(clamp_valve([2, -2, 0.5, np.nan, -np.inf], -1, 1),
                                  [1, -1, 0.5, 0, 0])       # non-finite -> neutral (0)
    np.testing.assert_array_equal(clamp_valve([np.nan, 5], [0.2, 0], [1, 1]), [0.2, 1])
    with pytest.raises(ValueError):
        clamp_valve([0], 1, -1)


# ---- property tests -------------------------------------------------------------------------

EXTREMES = [np.nan, np.inf, -np.inf, 1e308, -1e308, 5e-324, -0.0, 1e15, -1e15]

adversarial_target = st.one_of(
    hnp.arrays(np.float64, N, elements=st.floats(allow_nan=True, allow_infinity=True)),
    hnp.arrays(np.float64, N, elements=st.sampled_from(EXTREMES)),
    hnp.arrays(np.float64, N, elements=st.floats(-1e6, 1e6)),
    st.sampled_from(EXTREMES).map(lambda v: np.full(N, v)),
    st.booleans().map(lambda b: np.where(np.arange(N) % 2 == b, 1e12, -1e12)),
    st.sampled_from([None, 'x', np.zeros(N - 1), np.zeros(N + 1), np.zeros((N, 2))]),
)
adversarial_dt = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, -0.002, 0.002, 1e-300, np.nan, np.inf, -np.inf, 1e9, 1e300]),
    st.floats(0.0, 0.2),
)


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1),
       stream=st.lists(st.tuples(adversarial_target, adversarial_dt), min_size=20, max_size=50))
def test_property_hypothesis_stream_never_violates_limits(seed, stream):
    lo, hi, rate, safe = make_limits(seed)
    lim = PressureLimiter(lo, hi, rate, safe)
    prev = lim.output
    check_step(lim, lo, hi, rate, prev, prev, 0.0)
    for target, dt in stream:
        out = lim.apply(target, dt)
        check_step(lim, lo, hi, rate, prev, out, dt)
        prev = out
        MESSAGES['hypothesis'] += 1


def _seeded_target(rng, kind, k, lo, hi):
    if kind == 0:
        return rng.uniform(lo - 1e5, hi + 1e5)                     # plausible, sometimes outside
    if kind == 1:
        v = rng.uniform(-1e6, 1e6, N)
        v[rng.random(N) < 0.3] = np.nan                             # sparse NaNs
        return v
    if kind == 2:
        return np.where((np.arange(N) + k) % 2 == 0, 1e300, -1e300)  # alternating extremes
    if kind == 3:
        return rng.choice(EXTREMES, size=N)
    if kind == 4:
        return -np.abs(rng.normal(0, 1e7, N))                       # negative
    if kind == 5:
        return np.full(N, rng.choice([np.inf, -np.inf, np.nan]))
    return [None, np.zeros(N + 3), 'garbage'][k % 3]


def _seeded_dt(rng):
    u = rng.random()
    if u < 0.6:
        return 0.002 * rng.uniform(0.5, 1.5)
    if u < 0.7:
        return rng.choice([0.0, -0.002, np.nan, np.inf, -np.inf])
    if u < 0.8:
        return 10 ** rng.uniform(0, 300)                            # huge
    return rng.uniform(-1, 1) * 10 ** rng.uniform(-6, 1)


@pytest.mark.parametrize('seed', range(5))
def test_property_seeded_stream_never_violates_limits(seed):
    rng = np.random.default_rng(1000 + seed)
    lo, hi, rate, safe = make_limits(seed)
    lim = PressureLimiter(lo, hi, rate, safe)
    lim.reset(rng.uniform(lo, hi))
    prev = lim.output
    kinds = set()
    for k in range(SEEDED_STEPS):
        kind = int(rng.integers(0, 7))
        kinds.add(kind)
        target = _seeded_target(rng, kind, k, lo, hi)
        dt = _seeded_dt(rng)
        out = lim.apply(target, dt)
        check_step(lim, lo, hi, rate, prev, out, dt)
        prev = out
        MESSAGES['seeded'] += 1
    # this stream on its own: every kind of hostile target, and every guard of the limiter hit
    assert kinds == set(range(7))
    c = lim.counters
    assert lim.clamp_hits > 0 and lim.rate_hits > 0 and lim.nonfinite_hits > 0
    assert c.dt_hits > 0 and c.shape_hits > 0, c


@pytest.fixture(scope='module', autouse=True)
def _message_count_report(request):
    """Prints how many messages this module's property tests injected (no assertion: each
    test checks its own stream, whatever ran before it)."""
    yield
    total = MESSAGES['hypothesis'] + MESSAGES['seeded']
    if not total:
        return
    from node_harness import FaultSummary
    summary = FaultSummary()
    summary.add('limiter: hypothesis + seeded hostile streams', total)
    capture = request.config.pluginmanager.getplugin('capturemanager')
    with capture.global_and_fixture_disabled():
        print(f"\n[limits property tests] messages injected: hypothesis={MESSAGES['hypothesis']} "
              f"seeded={MESSAGES['seeded']} total={total}")
        summary.print_table('PressureLimiter property tests')
