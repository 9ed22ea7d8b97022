"""The driver's plant-model check (issue 10, "the driver checks the measured pressures against its
own plant model"): a spoofed sensor (0 Pa), a frozen one and a stuck valve trip within a bounded
time naming the muscle(s); the closed loop on the real plant, with any delay the model allows,
does not trip."""
from __future__ import annotations

import numpy as np
import pytest

from bip_ros.control.limits import clamp_valve, valve_bounds
from bip_ros.control.pid import PidController, PidGains
from bip_ros.control.plant_check import PlantCheck
from bip_ros.params import MuscleSet, load_node
from bip_ros.sim.plant import PamPlant, PlantParams

M = MuscleSet.load()
MODEL = PlantParams.load()
DT = 0.002


def loop(seconds=5.0, delay_ticks=0, jitter=0, spoof=None, stuck=None, frozen_at=None,
         stall=None, lost=None, seed=0, check=None, ticks=None):
    """PID + PamPlant (shipped parameters) + PlantCheck on a handshake-like reference (rest ->
    max over 1 s, back to rest over 0.3 s). ``spoof(t, true_meas) -> meas or None``; ``stuck``:
    (t0, muscle, Pa) the valve of that muscle establishes Pa from t0; ``stall``: (t0, s) the
    driver does not tick for s seconds (the plant vents to rest as a device watchdog would);
    ``lost``: [(t0, s), ...] the driver does not tick for s seconds and the plant advances only
    0.05 s on its last command meanwhile (the internal backend's step cap on a loaded machine).
    ``ticks``: a repeating pattern of tick lengths (s) instead of DT (late ticks and their
    catch-up burst); the plant then steps by the same lengths, as the internal backend does.
    Returns (trip time or None, check, worst true pressure - max)."""
    rng = np.random.default_rng(seed)
    plant = PamPlant(PlantParams.load(), n=M.n, p0=M.rest_pa, seed=seed)
    g = PidGains.load()
    lo, hi = valve_bounds(g.out_min, g.out_max, M.max_pa)
    pid = PidController(g.kp, g.ki, g.kd, g.out_min, hi, g.i_limit, kff=g.kff, n=M.n)
    pid.reset(M.rest_pa)
    chk = check or PlantCheck(MODEL, M.n, DT, M.rest_pa, names=M.names)
    meas = plant.measure()
    sent, worst, applied = [M.rest_pa.copy()], -np.inf, M.rest_pa.copy()
    last = plant_last = 0.0         # the driver's last tick; the plant's time
    pattern = tuple(ticks or (DT,))
    for i in range(1, int(seconds / (sum(pattern) / len(pattern)))):
        t = sum(pattern) * (i // len(pattern)) + sum(pattern[:i % len(pattern)])
        if stall is not None and stall[0] <= t < stall[0] + stall[1]:
            plant.step(M.rest_pa, t - plant_last)       # driver silent: the device vents
            plant_last = t
            continue
        stalled = [t0 for t0, s in (lost or ()) if t0 <= t < t0 + s]
        if stalled:                                     # one capped plant step, then nothing
            if t - stalled[0] < pattern[0] / 2:
                plant.step(applied, 0.05)
            plant_last = t
            continue
        dt = t - last                                   # as the driver's tick: read the plant
        meas = plant.step(applied, t - plant_last)      # advanced over the elapsed time with
        last = plant_last = t                           # the command written last tick
        worst = max(worst, float(np.max(plant.true_pressure - M.max_pa)))
        if spoof is not None:
            fake = spoof(t, meas)
            meas = meas if fake is None else fake
        up, down = np.clip((t - 1.0) / 1.0, 0, 1), np.clip((t - 3.5) / 0.3, 0, 1)
        ref = M.rest_pa + (up - down) * (M.max_pa - M.rest_pa)
        cmd = clamp_valve(pid.step(ref, meas, dt), lo, hi)
        if chk.step(cmd, meas, dt, True):
            return t, chk, worst
        sent.append(cmd)
        d = delay_ticks + (int(rng.integers(0, jitter + 1)) if jitter else 0)
        applied = sent[max(0, len(sent) - 1 - d)].copy()
        if stuck is not None and t >= stuck[0]:
            applied[stuck[1]] = stuck[2]
    return None, chk, worst


@pytest.mark.parametrize('delay_ticks,jitter', [(0, 0), (50, 0), (150, 0), (0, 100)])
def test_the_real_plant_with_any_allowed_delay_does_not_trip(delay_ticks, jitter):
    t, chk, _ = loop(delay_ticks=delay_ticks, jitter=jitter)
    print(f'\ndelay {delay_ticks} ticks (+jitter {jitter}): worst excess outside the envelope '
          f'{chk.worst_excess_pa:.0f} Pa (margin {chk.margin_pa:g})')
    assert t is None, chk.fault
    assert chk.worst_excess_pa < 0.5 * chk.margin_pa     # headroom: noise only (~4 sigma)
    assert chk.worst_excess_pa > 0.0                     # the noise does leave the envelope


@pytest.mark.parametrize('ticks', [(0.018,) + (0.0002,) * 9, (0.03, 0.0005, 0.0005),
                                   (0.001, 0.003)])
def test_irregular_ticks_do_not_trip(ticks):
    """A loaded machine: late ticks followed by catch-up bursts (the window is in seconds)."""
    t, chk, _ = loop(ticks=ticks)
    assert t is None, chk.fault
    spoofed = loop(ticks=ticks, spoof=lambda t, m: np.zeros(M.n) if t >= 2.0 else None)
    assert spoofed[0] is not None and spoofed[0] - 2.0 < 0.3


def test_a_sensor_spoofed_at_zero_trips_within_the_persistence_count_naming_every_muscle():
    t0 = 2.0
    t, chk, worst = loop(spoof=lambda t, m: np.zeros(M.n) if t >= t0 else None)
    assert t is not None and t - t0 <= (chk.samples + 1) * DT
    print(f'\nspoof at 0 Pa: tripped {1e3 * (t - t0):.0f} ms after onset: {chk.fault[:120]}')
    assert chk.faulted_muscles == list(range(M.n))
    assert M.names[0] in chk.fault and 'and 21 more' in chk.fault
    assert worst <= 0.0


def test_a_spoof_below_the_margin_does_not_trip_and_one_above_it_does():
    small = loop(spoof=lambda t, m: m - 5000.0 if t >= 2.0 else None)
    assert small[0] is None
    t, chk, worst = loop(spoof=lambda t, m: m - 20000.0 if t >= 2.0 else None)
    # at the end of a move: within the latency window + dead time + the persistence count
    assert t is not None and t - 2.0 <= 0.3 + MODEL.dead_time_s + (chk.samples + 1) * DT
    assert worst <= 0.0          # the loop chased the offset, but the valve clamp holds max


def test_a_stuck_valve_trips_naming_its_muscle():
    t0, k = 4.0, 3                        # the valve sticks at 450 kPa while the arm goes to rest
    t, chk, _ = loop(stuck=(t0, k, 450e3))
    assert t is not None and t - t0 < 0.2, (t, chk.fault)
    print(f'\nstuck valve: tripped {1e3 * (t - t0):.0f} ms after onset: {chk.fault}')
    assert chk.faulted_muscles == [k] and M.names[k] in chk.fault


def test_a_frozen_sensor_trips_even_at_rest():
    held = {}

    def frozen(t, m):
        if t >= 0.5:
            held.setdefault('v', m.copy())
            return held['v'].copy()
        return None
    t, chk, _ = loop(seconds=1.0, spoof=frozen)
    assert t is not None and t - 0.5 <= (chk.frozen_samples + 1) * DT
    assert 'frozen' in chk.fault
    off = PlantCheck(MODEL, M.n, DT, M.rest_pa, frozen_samples=0)
    assert loop(seconds=1.0, spoof=frozen, check=off)[0] is None   # at rest, nothing moves


def test_a_replayed_recording_trips_once_the_commands_move():
    other = PamPlant(PlantParams.load(), n=M.n, p0=M.rest_pa, seed=7)   # a recording at rest
    rec = [other.step(M.rest_pa, DT) for _ in range(3000)]
    t, chk, _ = loop(spoof=lambda t, m: rec[int(t / DT)] if t >= 0.5 else None)
    # the move starts at 1.0 s; bound: dead time + latency window + the lag (tau <= 0.13 s)
    assert t is not None and 1.0 < t < 1.0 + MODEL.dead_time_s + 0.3 + 0.13 + 0.05
    assert 'outside the plant model' in chk.fault


def test_a_driver_stall_during_which_the_device_vents_does_not_trip():
    t, chk, _ = loop(stall=(2.5, 0.5))     # pressurised; the device vents; the driver resumes
    assert t is None, chk.fault


@pytest.mark.parametrize('t0', [1.1, 3.5])                # rising, falling
def test_stalls_that_the_plant_step_cap_turns_into_lost_time_do_not_trip(t0):
    stalls = [(t0 + 0.15 * i, 0.09) for i in range(6)]    # below gap_s: no widening
    t, chk, _ = loop(lost=stalls)
    assert t is None, chk.fault


def test_the_fault_is_latched_until_reset_and_the_status_names_it():
    t, chk, _ = loop(spoof=lambda t, m: np.zeros(M.n) if t >= 2.0 else None)
    fault = chk.fault
    assert chk.step(M.rest_pa, M.rest_pa, DT) == fault
    assert chk.status()['fault'] == fault
    chk.reset(M.rest_pa)
    assert chk.fault is None and chk.step(M.rest_pa, M.rest_pa, DT) is None


def test_bad_model_or_settings_are_refused():
    params = dict(load_node('sim_plant'))
    with pytest.raises(ValueError, match='tau_s'):
        PlantParams.from_params({**params, 'tau_s': [0.0, 0.1]})
    with pytest.raises(ValueError, match='missing'):
        PlantParams.from_params({k: v for k, v in params.items() if k != 'dead_time_s'})
    with pytest.raises(ValueError):
        PlantCheck(MODEL, M.n, DT, M.rest_pa, samples=0)
    with pytest.raises(ValueError):
        PlantCheck(MODEL, M.n, 0.0, M.rest_pa)


def test_the_check_and_the_simulator_read_one_plant_dataclass():
    """One home for the plant's numbers: the simulator's parameters are the check's model, and
    the reachable set's rates are the same file's."""
    from bip_ros.core.feasible import ReachableSet
    from bip_ros.params.plant import PlantParams as Home
    import bip_ros.control.plant_check as pc
    assert PlantParams is Home and not hasattr(pc, 'PlantModel')
    reach = ReachableSet.load(M)
    lim = np.asarray(M.max_rate_pa_s, float) * float(load_node('smoother')['max_rate_fraction'])
    assert np.array_equal(reach.rise, np.minimum(lim, MODEL.max_fill_rate_pa_per_s))
    assert np.array_equal(reach.fall, np.minimum(lim, MODEL.max_exhaust_rate_pa_per_s))
