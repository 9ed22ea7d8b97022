"""Plant step response (dead time, pressure-dependent lag) and PID tracking."""
import numpy as np
import pytest

from bip_ros.control.pid import PidController, PidGains
from bip_ros.sim.plant import PamPlant, PlantParams

DT = 0.002


def _open_loop_step(params, p0, p1, t_end=1.0):
    plant = PamPlant(params, n=1, p0=p0)
    t, p = [], []
    for i in range(int(t_end / DT)):
        plant.step(np.array([p1]), DT)
        t.append((i + 1) * DT)
        p.append(plant.true_pressure[0])
    return np.array(t), np.array(p)


def test_no_response_before_the_dead_time():
    prm = PlantParams.load()
    t, p = _open_loop_step(prm, 3e5, 4e5)
    assert np.all(p[t < prm.dead_time_s - 1e-9] == 3e5)
    assert p[np.searchsorted(t, prm.dead_time_s + 0.01)] > 3e5 + 1e3


@pytest.mark.parametrize('p0', [1e5, 3e5, 5.5e5])
def test_63_percent_rise_time_matches_tau_at_that_pressure(p0):
    prm = PlantParams.load(hysteresis_pa=0.0)
    step = 2e4  # small: the lag, not the flow limit, shapes the response
    t, p = _open_loop_step(prm, p0, p0 + step)
    t63 = t[np.argmax(p >= p0 + 0.632 * step)] - prm.dead_time_s
    tau = float(prm.tau(p0 + 0.5 * step))
    assert t63 == pytest.approx(tau, rel=0.1, abs=2 * DT)


def test_slow_lag_at_high_pressure_fast_at_low():
    prm = PlantParams.load()
    assert prm.tau(1e5) < 0.06 and prm.tau(6e5) > 0.11


def test_pressure_stays_within_hard_limits():
    prm = PlantParams.load()
    plant = PamPlant(prm, n=2, p0=[1e5, 5e5])
    rng = np.random.default_rng(3)
    for _ in range(500):
        plant.step(np.array([-1e6, 5e6]) + rng.normal(0, 1e5, 2), DT)
        p = plant.true_pressure
        assert np.all(p >= 0.0) and np.all(p <= prm.supply_pressure_pa)
    assert p[0] <= prm.hysteresis_pa + 1.0
    assert p[1] >= prm.supply_pressure_pa - prm.hysteresis_pa - 500.0


def test_measured_dt_is_honoured():
    prm = PlantParams.load(sensor_noise_std_pa=0.0)
    a, b = PamPlant(prm, 1, 2e5), PamPlant(prm, 1, 2e5)
    for _ in range(100):
        a.step(np.array([3e5]), 0.002)
    for _ in range(50):
        b.step(np.array([3e5]), 0.004)
    assert a.true_pressure[0] == pytest.approx(b.true_pressure[0], rel=2e-3)


@pytest.mark.parametrize('p0, p1', [(1.5e5, 3.5e5), (3.5e5, 1.5e5), (1e5, 5.5e5), (4e5, 5e5)])
def test_pid_and_plant_settle_within_2_percent_in_half_a_second(p0, p1):
    prm, gains = PlantParams.load(), PidGains.load()
    plant = PamPlant(prm, n=3, p0=p0, seed=7)
    pid = PidController.from_gains(gains, 3)
    meas = plant.measure()
    true = []
    for _ in range(int(1.5 / DT)):
        meas = plant.step(pid.step(np.full(3, p1), meas, DT), DT)
        true.append(plant.true_pressure)
    err = np.abs(np.array(true) - p1) > 0.02 * abs(p1 - p0)
    last_bad = np.flatnonzero(err.any(axis=1))
    settle = (last_bad[-1] + 1) * DT if last_bad.size else 0.0
    assert settle < 0.5


def test_pid_holds_last_command_on_bad_dt_and_clamps_output():
    pid = PidController(2.0, 10.0, 0.0, 0.0, 6e5, 1e5, n=2)
    c1 = pid.step(np.array([5e5, 1e5]), np.array([1e5, 1e5]), 0.002)
    for dt in (0.0, -0.01, float('nan'), float('inf')):
        assert np.array_equal(pid.step(np.array([0, 0]), np.array([9e5, 9e5]), dt), c1)
    big = pid.step(np.array([1e7, 0]), np.array([0, 1e7]), 0.002)
    assert big[0] == 6e5 and big[1] == 0.0


def test_pid_integral_does_not_wind_up_while_saturated():
    pid = PidController(1.0, 50.0, 0.0, 0.0, 2e5, 1e6, n=1)
    for _ in range(1000):
        pid.step(np.array([5e5]), np.array([0.0]), 0.002)
    # once the error reverses, the output leaves saturation at once
    out = pid.step(np.array([1e5]), np.array([2e5]), 0.002)
    assert out[0] < 2e5
