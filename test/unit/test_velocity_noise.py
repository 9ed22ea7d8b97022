"""The relative phase-velocity process noise (``FilterConfig.velocity_noise_floor``): the
phase-acceleration noise scales with (v / prior mean velocity)^2, floored."""
import numpy as np
import pytest

from bip_ros.core.filter import BipFilter
from bip_ros.core.filter_config import FilterConfig
from bip_ros.core.model import BipModel
from bip_ros.core.synthetic import make_demos

RATE = 30.0
PAPER = {'stillness_false_alarm': 0.0}


@pytest.fixture(scope='module')
def model():
    demos, _, _ = make_demos(n_demos=40, n_obs=2, n_ctl=2, seed=5)
    return BipModel.train(demos, slice(0, 2), n_basis=8, sample_rate_hz=RATE)


def _added_phase_noise(model, floor, velocity, dt=1.0 / RATE):
    """The (phase, velocity) covariance one predict adds on top of G P G'."""
    cfg = FilterConfig(phase_accel_noise=1e-3, velocity_noise_floor=floor,
                        full_covariance=True, **PAPER)
    f = BipFilter(model, cfg)
    f.reset(phase_velocity=velocity)
    P = f.covariance()[:2, :2]
    G = np.array([[1.0, dt], [0.0, 1.0]])
    f.predict(dt)
    return f.covariance()[:2, :2] - G @ P @ G.T


def test_noise_scales_with_the_square_of_the_relative_velocity(model):
    v0 = model.phase_velocity_mean
    const = _added_phase_noise(model, None, 2 * v0)
    at_mean = _added_phase_noise(model, 0.2, v0)
    double = _added_phase_noise(model, 0.2, 2 * v0)
    np.testing.assert_allclose(at_mean, const, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(double, 4.0 * const, rtol=1e-9, atol=1e-15)


def test_floor_bounds_the_noise_of_a_stopped_phase(model):
    const = _added_phase_noise(model, None, 0.0)
    stopped = _added_phase_noise(model, 0.3, 0.0)
    np.testing.assert_allclose(stopped, 0.09 * const, rtol=1e-9, atol=1e-15)
    assert np.all(np.linalg.eigvalsh(stopped) > 0)


def test_off_is_the_constant_noise_filter(model):
    rng = np.random.default_rng(7)
    y = rng.normal(size=(60, 2)) * 0.01 + model.mean_w[:1]
    a = BipFilter(model, FilterConfig(**PAPER))
    b = BipFilter(model, FilterConfig(velocity_noise_floor=None, **PAPER))
    for k in range(y.shape[0]):
        a.assimilate(y[k], 1.0 / RATE)
        b.assimilate(y[k], 1.0 / RATE)
    np.testing.assert_array_equal(a.mean(), b.mean())


def test_faster_estimate_is_less_certain_than_slower(model):
    """Same observations, higher velocity: the posterior velocity std is larger (the paper's
    account of the larger spread at fast speed)."""
    v0 = model.phase_velocity_mean
    stds = []
    for v in (0.5 * v0, v0, 2 * v0):
        f = BipFilter(model, FilterConfig(velocity_noise_floor=0.2, **PAPER))
        f.reset(phase_velocity=v)
        for _ in range(15):
            f.predict(1.0 / RATE)
        stds.append(f.phase_velocity_std)
    assert stds[0] < stds[1] < stds[2]


@pytest.mark.parametrize('bad', [0.0, -0.1, float('nan'), float('inf')])
def test_bad_floor_is_refused(model, bad):
    with pytest.raises(ValueError, match='velocity_noise_floor'):
        BipFilter(model, FilterConfig(velocity_noise_floor=bad))
