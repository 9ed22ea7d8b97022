"""AlphaBetaSmoother with steps shorter than its tuned period (the smoother node's extra tick
on a new trajectory, tick_on_trajectory)."""
import numpy as np
import pytest

from bip_ros.core.smoother import AlphaBetaSmoother


def _pair():
    a, b = AlphaBetaSmoother(0.9, 0.2), AlphaBetaSmoother(0.9, 0.2)
    for s in (a, b):
        s.reset(np.zeros(3), np.array([1e4, 0.0, -1e4]))
    return a, b


def test_nominal_steps_are_unchanged():
    a, b = _pair()
    rng = np.random.default_rng(0)
    for _ in range(20):
        tgt, dt = rng.normal(0, 1e4, 3), rng.uniform(0.1, 0.3)
        np.testing.assert_array_equal(a.step(tgt, dt), b.step(tgt, dt, 0.1))
        np.testing.assert_array_equal(a.v, b.v)


@pytest.mark.parametrize('dt', [0.002, 0.01, 0.05])
def test_a_short_step_does_not_kick_the_velocity(dt):
    """A 1 kPa re-plan jump seen after ``dt``: the velocity changes by at most beta / 0.1 s
    x the residual with the nominal period (without it: beta / dt, up to 50x that)."""
    a, b = _pair()
    jump = np.full(3, 1e3)
    v0 = a.v.copy()
    a.step(a.x + a.v * dt + jump, dt)
    b.step(b.x + b.v * dt + jump, dt, 0.1)
    assert np.all(np.abs(b.v - v0) <= 0.2 / 0.1 * 1e3 + 1e-9)
    assert np.all(np.abs(a.v - v0) > np.abs(b.v - v0))
    # two half steps move about as far as one full step towards a held target
    c, d = _pair()
    tgt = np.full(3, 5e3)
    c.step(tgt, 0.1, 0.1)
    d.step(tgt, 0.05, 0.1)
    d.step(tgt, 0.05, 0.1)
    np.testing.assert_allclose(d.x, c.x, rtol=0.2, atol=300.0)
