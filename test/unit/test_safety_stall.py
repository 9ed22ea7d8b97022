"""Issue 10 follow-up (ROS-free, deterministic): the rate limit holds across a driver stall.

While the driver is stopped (SIGSTOP, GC pause, CPU steal) the device watchdog vents the
plant; on resume the command must climb back from the measured pressure at
``max_rate_pa_per_s``, not at the valve's fill rate (4 MPa/s). The driver's chain
(SafetySupervisor + PressureLimiter -> PID -> valve clamp, shipped parameters) runs against the
in-process plant with the device watchdog (CommandTimeout) of sim_plant, with and without
:class:`~bip_ros.control.limits.StallReseed`, for stalls from just above the device timeout
to 2.5 s.

Rise-rate bound. The true pressure (noise-free) is differenced over ``W`` = 20 ms. The
limiter bounds the *target's* rate; the closed loop (PID P term leading the ramp, the plant's
lag) lets the muscle rise faster than that in any ordinary rate-limited step: 1.44 x the limit
for a step rest -> half-way in this chain, computed here as the baseline. After a stall the
slope must stay within that baseline + ``RATE_ALLOWANCE`` (0.1 x the limit: the plant keeps
venting for its 30 ms dead time after the resume, the re-seed follows it down in 10 kPa
steps; the PID's reaction to the 800 Pa noise is smoothed by the 45 ms lag to ~5 % of the
limit over 20 ms). Without the rule the plant refills at its 4 MPa/s fill limit (4 x): the test
fails on the code before the fix.
"""
from __future__ import annotations

import numpy as np
import pytest

from bip_ros.control.limits import PressureLimiter, StallReseed, clamp_valve, valve_bounds
from bip_ros.control.pid import PidController, PidGains
from bip_ros.control.valve_io import CommandTimeout
from bip_ros.control.watchdog import SafetySupervisor
from bip_ros.params import MuscleSet, load_node
from bip_ros.sim.plant import PamPlant, PlantParams

DT = 0.002
W_TICKS = 10                    # 20 ms slope window
RATE_ALLOWANCE = 0.1
DRIVER = load_node('pam_driver')
PLANT_NODE = load_node('sim_plant')
M = MuscleSet.load()
TARGET = M.rest_pa + 0.5 * (M.max_pa - M.rest_pa)


def _stall_run(stall_s: float, reseed: bool, seed: int = 1) -> dict:
    """Settle at TARGET, stall the controller for ``stall_s`` (plant vented by the device
    watchdog), resume for 1.5 s. Returns the true pressures after resume and read-outs."""
    p = DRIVER
    lim = PressureLimiter(M.min_pa, M.max_pa, M.max_rate_pa_s, M.rest_pa, max_dt_s=0.05)
    sup = SafetySupervisor(lim, p['reference_timeout_s'], p['state_timeout_s'],
                           p['ramp_time_s'], p['recover_hold_s'],
                           overpressure_pa=M.max_pa + p['overpressure_margin_pa'],
                           overpressure_samples=p['overpressure_samples'])
    g = PidGains.load()
    lo, hi = valve_bounds(p['out_min'], p['out_max'], M.max_pa)
    pid = PidController(g.kp, g.ki, g.kd, g.out_min, hi, g.i_limit, kff=g.kff, n=M.n)
    plant = PamPlant(PlantParams.load(), n=M.n, p0=M.rest_pa, seed=seed)
    wd = CommandTimeout(M.rest_pa, M.rest_pa, PLANT_NODE['command_timeout_s'])
    rule = StallReseed(gap_s=p['device_timeout_s'])
    meas = plant.measure()
    lim.reset(np.clip(meas, M.min_pa, M.max_pa))
    pid.reset(lim.output)
    t, state = 0.0, {'meas': meas}

    def tick(dt: float) -> None:
        nonlocal t
        t += dt
        meas = state['meas']
        sup.feed_reference(t)
        sup.feed_state(t, meas)
        if reseed:
            mask = rule.select(t, dt, lim.output, meas, True)
            if mask.any():
                sup.reseed(meas, mask, t)
                pid.reset_channels(mask, lim.output)
        target, _ = sup.target(TARGET, t)
        cmd = clamp_valve(pid.step(target, meas, dt), lo, hi)
        wd.feed(t, cmd)
        state['meas'] = plant.step(wd.command(t), DT)

    settle = [plant.true_pressure.copy()]
    for _ in range(int(3.0 / DT)):          # settle at the target (a step rest -> TARGET)
        tick(DT)
        settle.append(plant.true_pressure.copy())
    settle = np.array(settle)
    settle_ratio = float(np.max((settle[W_TICKS:] - settle[:-W_TICKS]) / (W_TICKS * DT)
                                / M.max_rate_pa_s))
    before = plant.true_pressure.copy()
    steps = int(round(stall_s / DT))
    for k in range(1, steps):               # the driver is stopped; the device vents
        state['meas'] = plant.step(wd.command(t + k * DT), DT)
    at_resume = plant.true_pressure.copy()
    gap = steps * DT
    true = [plant.true_pressure.copy()]
    tick(gap)
    true.append(plant.true_pressure.copy())
    for _ in range(int(1.5 / DT)):
        tick(DT)
        true.append(plant.true_pressure.copy())
    true = np.array(true)
    slope = (true[W_TICKS:] - true[:-W_TICKS]) / (W_TICKS * DT)
    back = np.flatnonzero(np.all(np.abs(true - TARGET) < 15e3, axis=1))
    return {'settle_ratio': settle_ratio, 'before': before, 'at_resume': at_resume, 'true': true,
            'ratio': float(np.max(slope / M.max_rate_pa_s)),
            'worst_rate': float(np.max(slope)),
            'back_s': float(back[0] * DT) if back.size else float('inf'),
            'reseeded': rule.reseeded, 'vented': float(np.max(TARGET - at_resume))}


def _step_ratio() -> float:
    """Peak true-pressure slope / rate limit of an ordinary step rest -> TARGET."""
    r = _stall_run(0.0, reseed=True)        # no stall: the settling step itself
    return r['settle_ratio']


@pytest.mark.parametrize('stall_s', [0.15, 0.3, 0.5, 1.0, 2.5])
def test_after_a_stall_the_muscles_refill_at_the_rate_limit(stall_s):
    bound = _step_ratio() + RATE_ALLOWANCE
    fixed = _stall_run(stall_s, reseed=True)
    old = _stall_run(stall_s, reseed=False)
    print(f'\nstall {stall_s:g} s (vented by {fixed["vented"] / 1e3:.0f} kPa): worst rise '
          f'rate {old["worst_rate"] / 1e6:.2f} MPa/s ({old["ratio"]:.2f} x the limit), back '
          f'within 15 kPa after {old["back_s"]:.3f} s without the re-seed; '
          f'{fixed["worst_rate"] / 1e6:.2f} MPa/s ({fixed["ratio"]:.2f} x), '
          f'{fixed["back_s"]:.3f} s with it ({fixed["reseeded"]} muscle re-seeds); an '
          f'ordinary step: {bound - RATE_ALLOWANCE:.2f} x')
    assert np.all(np.abs(fixed['before'] - TARGET) < 15e3)      # it was at the target
    assert fixed['vented'] > 30e3                               # the device did vent
    assert old['ratio'] > 2.0 * bound                           # the hole this closes
    assert fixed['ratio'] <= bound
    assert fixed['reseeded'] >= M.n
    # it still gets back: the rate-limited travel plus the plant's lag and the PID settling
    travel = float(np.max((TARGET - fixed['at_resume']) / M.max_rate_pa_s))
    assert fixed['back_s'] <= travel + 0.6
    assert np.max(fixed['true']) <= np.max(M.max_pa)


def test_a_stall_shorter_than_the_device_timeout_reseeds_nothing():
    r = _stall_run(0.06, reseed=True)
    assert r['reseeded'] == 0 and r['vented'] < 15e3


def test_the_rule_only_lowers_and_only_once_per_gap():
    rule = StallReseed(gap_s=0.1, margin_pa=1000.0, window_s=0.5)
    out = np.array([300e3, 300e3, 300e3])
    # no gap: nothing, however far the measurement
    assert not rule.select(0.0, 0.002, out, np.zeros(3), True).any()
    # a gap opens the window; above the command (stuck valve, spoof) never selects
    meas = np.array([100e3, 299.5e3, 400e3])
    assert rule.select(1.0, 0.5, out, meas, True).tolist() == [True, False, False]
    assert not rule.select(1.002, 0.002, out, meas, True).any()       # the same: not again
    assert rule.select(1.004, 0.002, out, np.array([0, 0, 400e3]), False).sum() == 0  # not new
    # lower by more than the margin again (still venting): again; never when higher
    assert rule.select(1.006, 0.002, out, np.array([0, 0, 400e3]), True).tolist() == \
        [True, True, False]
    assert not rule.select(1.008, 0.002, out, np.array([50e3, 50e3, 0]) + 0.5e3, True)[:2].any()
    assert not rule.select(1.6, 0.002, out, np.zeros(3), True).any()   # window closed
    lim = PressureLimiter([0.0] * 3, 600e3, 1e6, 0.0)
    lim.reset([300e3, 300e3, 300e3])
    out = lim.reseed([100e3, 500e3, np.nan], [True, True, True])
    assert out.tolist() == [100e3, 300e3, 300e3] and lim.counters.reseed_hits == 2
