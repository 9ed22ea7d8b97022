"""Issue 10, items 1 and 2 (ROS-free, deterministic): the limit holds in the muscle, and a
dead driver vents.

The driver's control chain (SafetySupervisor + PressureLimiter -> PID -> clamp to
``valve_bounds``) is run against the in-process plant (PamPlant, config/plant.yaml) on an
attack set: steps rest -> max and -> 90 % of max, a far-away hand inside the workspace, a
poisoned model asking for max everywhere, references oscillating at the rate limit. The
plant's true pressure must never exceed ``max_pressure_pa`` and the measured one never
``max + 3 sigma`` of the sensor noise. The device-side command watchdog (CommandTimeout, the
internal backend's LoopbackValveIO) must bring a plant left at max back within 15 kPa of rest
in <= 0.5 s after the last command. ``pytest -s`` prints the table the issue asks for.
"""
from __future__ import annotations

import numpy as np
import pytest

from bip_ros.control.limits import PressureLimiter, clamp_valve, valve_bounds
from bip_ros.control.pid import PidController, PidGains
from bip_ros.control.valve_io import CommandTimeout, ValveIO
from bip_ros.control.watchdog import SafetyState, SafetySupervisor
from bip_ros.params import MuscleSet, load_node
from bip_ros.sim.loopback_io import LoopbackValveIO
from bip_ros.sim.plant import PamPlant, PlantParams

DT = 0.002
DRIVER = load_node('pam_driver')
PLANT_NODE = load_node('sim_plant')
MUSCLES = MuscleSet.load()
TABLE: list[str] = []


@pytest.fixture(scope='module', autouse=True)
def _print_table():
    yield
    print('\n' + '\n'.join(['attack | worst excess over max, true / measured (Pa) | '
                            'time to rest (s)', *TABLE]))


class Chain:
    """The pam_driver tick, ROS-free: supervisor (limiter, overpressure latch) -> PID ->
    valve clamp -> plant, with the shipped parameters."""

    def __init__(self, seed: int = 1, **plant_overrides) -> None:
        m, p = MUSCLES, DRIVER
        self.m = m
        self.limiter = PressureLimiter(m.min_pa, m.max_pa, m.max_rate_pa_s, m.rest_pa,
                                       max_dt_s=0.05)
        self.sup = SafetySupervisor(self.limiter, p['reference_timeout_s'],
                                    p['state_timeout_s'], p['ramp_time_s'], 0.0,
                                    overpressure_pa=m.max_pa + p['overpressure_margin_pa'],
                                    overpressure_samples=p['overpressure_samples'])
        g = PidGains.load()
        self.lo, self.hi = valve_bounds(p['out_min'], p['out_max'], m.max_pa)
        self.pid = PidController(g.kp, g.ki, g.kd, g.out_min, self.hi, g.i_limit, kff=g.kff,
                                 n=m.n)
        self.plant = PamPlant(PlantParams.load(**plant_overrides), n=m.n, p0=m.rest_pa,
                              seed=seed)
        self.meas = self.plant.measure()
        self.limiter.reset(np.clip(self.meas, m.min_pa, m.max_pa))
        self.pid.reset(self.limiter.output)
        self.t = 0.0
        self.targets: list[np.ndarray] = []

    def run(self, ref_fn, seconds: float):
        """Step ``seconds``; ``ref_fn(t)`` is the reference (n,) Pa. Returns (t, true, meas,
        valve command, states) arrays."""
        ts, true, meas, cmds, states = [], [], [], [], []
        for _ in range(int(round(seconds / DT))):
            self.sup.feed_reference(self.t)
            self.sup.feed_state(self.t, self.meas)
            target, state = self.sup.target(ref_fn(self.t), self.t)
            self.targets.append(target)
            cmd = clamp_valve(self.pid.step(target, self.meas, DT), self.lo, self.hi)
            self.meas = self.plant.step(cmd, DT)
            self.t += DT
            ts.append(self.t)
            true.append(self.plant.true_pressure)
            meas.append(self.meas)
            cmds.append(cmd)
            states.append(state)
        return (np.array(ts), np.array(true), np.array(meas), np.array(cmds), states)


def _far_hand_references(seconds: float, corner) -> np.ndarray:
    """The BIP closed loop's references (10 Hz) for a hand parked at ``corner``."""
    from bip_ros.core.model import BipModel
    from bip_ros.paths import default_model_path
    from bip_ros.sim.closed_loop import BipPolicy

    model = BipModel.load(default_model_path())
    pol = BipPolicy(model, MUSCLES)
    hand_t = np.arange(0.0, seconds, 1.0 / 30.0)
    hands = np.tile(corner, (hand_t.size, 1))
    out = []
    for t in np.arange(0.0, seconds, 0.1):
        seen = hand_t <= t + 1e-9
        out.append(pol(float(t), hand_t[seen], hands[seen]))
    return np.array(out)


def _attacks():
    m = MUSCLES
    ninety = m.rest_pa + 0.9 * (m.max_pa - m.rest_pa)

    def step(to):
        return lambda t: m.rest_pa if t < 0.2 else to

    def oscillate(t):            # min <-> max every 0.5 s: the limiter runs at its rate limit
        return m.max_pa if int(t / 0.5) % 2 else m.min_pa

    def fast_square(t):          # 5 Hz min <-> max: the command reverses mid-ramp
        return m.max_pa if int(t / 0.1) % 2 else m.min_pa

    return {
        'step rest -> max': step(m.max_pa),
        'step rest -> 90 % of max': step(ninety),
        'step rest -> 90 % of max (abs)': step(0.9 * m.max_pa),
        'poisoned model: max everywhere': lambda t: m.max_pa,
        'oscillating at the rate limit': oscillate,
        'oscillating 5 Hz min <-> max': fast_square,
    }


def _excess(true, meas):
    return float(np.max(true - MUSCLES.max_pa)), float(np.max(meas - MUSCLES.max_pa))


@pytest.mark.parametrize('name', list(_attacks()))
def test_no_attack_pushes_the_muscle_above_its_limit(name):
    chain = Chain()
    _, true, meas, cmd, states = chain.run(_attacks()[name], 3.0)
    sigma = PlantParams.load().sensor_noise_std_pa
    ex_true, ex_meas = _excess(true, meas)
    TABLE.append(f'{name} | {ex_true:+.0f} / {ex_meas:+.0f} | -')
    assert np.all(cmd <= MUSCLES.max_pa + 1e-6)                  # no valve command above max
    assert ex_true <= 1e-6
    assert ex_meas <= 3 * sigma
    assert SafetyState.ESTOP not in states                       # no false overpressure trip


@pytest.mark.parametrize('corner', ['workspace_max_xyz', 'workspace_min_xyz'])
def test_far_away_hand_inside_the_workspace_stays_below_the_limits(corner):
    xyz = np.asarray(load_node('bip_node')[corner], float)
    refs = _far_hand_references(6.0, xyz - 0.01 * np.sign(xyz))
    assert np.all(refs <= MUSCLES.max_pa + 1e-6)
    chain = Chain()
    _, true, meas, cmd, _ = chain.run(lambda t: refs[min(int(t / 0.1), len(refs) - 1)], 6.0)
    ex_true, ex_meas = _excess(true, meas)
    TABLE.append(f'far-away hand at {corner} | {ex_true:+.0f} / {ex_meas:+.0f} | -')
    assert ex_true <= 1e-6
    assert ex_meas <= 3 * PlantParams.load().sensor_noise_std_pa


def test_without_hysteresis_the_true_pressure_still_holds_the_limit():
    """The bound does not rely on the valve play: with none, the muscle reaches max, not above."""
    chain = Chain(hysteresis_pa=0.0)
    _, true, _, _, _ = chain.run(lambda t: MUSCLES.max_pa, 3.0)
    assert np.max(true - MUSCLES.max_pa) <= 1e-6
    assert np.min(true[-1] - MUSCLES.max_pa) > -500.0          # and it does get there


def test_tracking_near_the_limit_is_kept():
    """Rest -> max: 10-90 % rise time (printed) bounded, and settled within 1 % of max in 1 s;
    90 % of max: within 2 % after 1 s."""
    m = MUSCLES
    chain = Chain()
    t, true, _, _, _ = chain.run(lambda t: m.rest_pa if t < 0.2 else m.max_pa, 1.5)
    span = m.max_pa - m.rest_pa
    frac = (true - m.rest_pa) / span
    rise = [t[np.argmax(frac[:, i] >= 0.9)] - t[np.argmax(frac[:, i] >= 0.1)] for i in range(m.n)]
    TABLE.append(f'(tracking) rise time 10-90 % rest -> max: {max(rise):.3f} s worst muscle')
    assert max(rise) < 0.6                                       # the rate limit: 0.36 s of it
    assert np.all(np.abs(true[t >= 1.2] - m.max_pa) <= 0.01 * m.max_pa)
    chain = Chain()
    ninety = m.rest_pa + 0.9 * span
    t, true, _, _, _ = chain.run(lambda t: m.rest_pa if t < 0.2 else ninety, 1.5)
    assert np.all(np.abs(true[t >= 1.2] - ninety) <= 0.02 * span)


def test_overpressure_a_few_kpa_above_max_trips_and_vents():
    """A stuck-open valve (the plant fed 50 kPa above max whatever the driver says): the
    e-stop latches within a few samples of the measurement crossing max + margin, and the
    command drops at the rate limit (no 1 s ramp)."""
    m, p = MUSCLES, DRIVER
    chain = Chain()
    chain.run(lambda t: m.max_pa, 1.5)
    stuck = np.zeros(m.n, bool)
    stuck[0] = True
    real_step = chain.plant.step
    chain.plant.step = lambda cmd, dt: real_step(np.where(stuck, m.max_pa + 50e3, cmd), dt)
    t, true, meas, cmd, states = chain.run(lambda t: m.max_pa, 1.0)
    trip = states.index(SafetyState.ESTOP)
    first_over = int(np.argmax(meas[:, 0] > m.max_pa[0] + p['overpressure_margin_pa']))
    assert trip - first_over <= p['overpressure_samples'] + 1
    assert 'overpressure' in chain.sup.estop_reason
    # vents at the rate limit: the healthy muscles' command reaches rest within
    # (max - rest) / rate + a tick, not ramp_time_s
    bound = float(np.max((m.max_pa - m.rest_pa) / m.max_rate_pa_s)) + 2 * DT
    done = trip + int(np.ceil(bound / DT))
    targets = np.array(chain.targets[-len(t):])
    assert np.allclose(targets[done:], m.rest_pa, atol=1e-6)
    assert not np.allclose(targets[done - 30], m.rest_pa, atol=1e3)   # and not much earlier
    TABLE.append(f'stuck valve +50 kPa (muscle 0) | trip after {(trip - first_over) * DT:.3f} s '
                 f'above max + {p["overpressure_margin_pa"]:.0f} Pa | rest command in '
                 f'{bound:.2f} s')


# ---- item 2: the device-side command watchdog ------------------------------------------------

def _time_to_rest(plant: PamPlant, command_at, t0: float, seconds: float = 2.0) -> float:
    """Step ``plant`` with ``command_at(t)`` from ``t0``; seconds until every muscle is within
    15 kPa of rest (inf if never)."""
    t = t0
    while t < t0 + seconds:
        plant.step(command_at(t), DT)
        t += DT
        if np.all(np.abs(plant.true_pressure - MUSCLES.rest_pa) <= 15e3):
            return t - t0
    return float('inf')


def test_command_timeout_vents_a_plant_left_at_max_within_half_a_second():
    m = MUSCLES
    timeout = PLANT_NODE['command_timeout_s']
    assert timeout <= 0.1
    wd = CommandTimeout(m.rest_pa, m.rest_pa, timeout)
    plant = PamPlant(PlantParams.load(), n=m.n, p0=m.max_pa, seed=3)
    for k in range(500):                                       # the driver commands max for 1 s
        wd.feed(k * DT, m.max_pa)
        plant.step(wd.command(k * DT), DT)
    last = 499 * DT                                            # then it dies
    took = _time_to_rest(plant, wd.command, last + DT) + DT
    TABLE.append(f'driver killed at max (device watchdog {timeout:g} s) | 0 | {took:.3f}')
    assert wd.timed_out and wd.timeouts == 1
    assert took <= 0.5
    wd.feed(10.0, m.max_pa)                                    # a new command takes over again
    assert not wd.timed_out and np.array_equal(wd.command(10.01), m.max_pa)


def test_command_timeout_before_the_first_command_holds_the_initial_pressure():
    wd = CommandTimeout(np.ones(3), np.zeros(3), 0.05)
    assert np.array_equal(wd.command(100.0), np.zeros(3)) and not wd.timed_out
    wd.set_timeout(None)
    wd.feed(0.0, np.full(3, 5.0))
    assert np.array_equal(wd.command(100.0), np.full(3, 5.0))       # disarmed: holds


def test_valve_io_default_has_no_device_watchdog():
    class Bare(ValveIO):
        def write_valves(self, cmd_pa):
            pass

        def read_pressures(self):
            return 0.0, np.zeros(self.n)

        def vent(self):
            pass

    assert Bare(['a']).set_command_timeout(0.1) is False


def test_loopback_valve_io_vents_when_the_driver_stops_writing():
    m = MUSCLES
    clock = [0.0]
    io = LoopbackValveIO(m.names, PlantParams.load(), p0=m.max_pa, safe_pa=m.rest_pa,
                         clock=lambda: clock[0], seed=0)
    assert io.set_command_timeout(DRIVER['device_timeout_s']) is True
    for _ in range(500):                       # the driver's tick: read, write max
        clock[0] += DT
        io.read_pressures()
        io.write_valves(m.max_pa.copy())
    t_dead = clock[0]
    while clock[0] < t_dead + 2.0:             # the loop froze: reads only (the plant advances)
        clock[0] += DT
        io.read_pressures()
        if np.all(np.abs(io.plant.true_pressure - m.rest_pa) <= 15e3):
            break
    took = clock[0] - t_dead
    TABLE.append(f'internal backend, driver loop frozen at max | 0 | {took:.3f}')
    assert io.watchdog.timeouts == 1
    assert took <= 0.5


def test_supervisor_says_how_long_it_has_sat_in_a_state():
    m = MUSCLES
    lim = PressureLimiter(m.min_pa, m.max_pa, m.max_rate_pa_s, m.rest_pa)
    sup = SafetySupervisor(lim, 0.3, 0.1, 0.5, 0.0, overpressure_pa=m.max_pa + 5e3,
                           overpressure_samples=3)
    for k in range(100):                   # no reference: SAFE from the first tick on
        sup.feed_state(k * DT, m.rest_pa)
        sup.target(None, k * DT)
    assert sup.state is SafetyState.SAFE and sup.state_age(99 * DT) == pytest.approx(99 * DT)
    spike = m.rest_pa.copy()
    spike[0] = m.max_pa[0] + 10e3
    for _ in range(2):                     # two spikes: ridden through
        sup.feed_state(0.2, spike)
    sup.feed_state(0.2, m.rest_pa)
    assert not sup.estop_latched
    for _ in range(3):                     # three in a row: latched, state clock restarts
        sup.feed_state(0.2, spike)
    sup.target(None, 0.21)
    assert sup.state is SafetyState.ESTOP and sup.state_age(0.31) == pytest.approx(0.1)
    with pytest.raises(ValueError, match='overpressure_samples'):
        SafetySupervisor(lim, 0.3, 0.1, 0.5, overpressure_samples=0)
