"""Partner reaches: bell-shaped speed, delays in range, no movement for 'none'."""
import numpy as np
import pytest

from bip_ros.sim.partner import Partner, PartnerConfig, make_participants

RATE = 30.0
GOAL = np.array([0.42, -0.22, -0.12])


def _run(partner, t_end=8.0, robot=None):
    ts = np.arange(int(t_end * RATE)) / RATE
    xs = np.array([partner.sample(t, None if robot is None else robot(t)) for t in ts])
    return ts, xs


def _quiet(p):
    from dataclasses import replace
    return replace(p, noise_std_m=0.0)


@pytest.mark.parametrize('speed', ['fast', 'normal', 'slow'])
def test_lead_reach_has_a_bell_shaped_speed_profile(speed):
    person = _quiet(make_participants(1, seed=4)[0])
    partner = Partner(person, speed, 'lead', goal=GOAL, pause_s=1.0)
    ts, xs = _run(partner)
    v = np.linalg.norm(np.diff(xs, axis=0), axis=1) * RATE
    tv = ts[:-1] + 0.5 / RATE
    on, end = partner.onset_time, partner.end_time
    moving = (tv > on) & (tv < end)
    assert np.all(v[tv < on - 1 / RATE] == 0) and np.all(v[tv > end + 1 / RATE] < 1e-9)
    peak_t = tv[np.argmax(v)]
    assert abs(peak_t - 0.5 * (on + end)) < 0.1 * (end - on) + 1 / RATE
    vm = v[moving]
    k = np.argmax(vm)
    assert np.all(np.diff(vm[:k + 1]) >= -1e-9) and np.all(np.diff(vm[k:]) <= 1e-9)
    assert vm[0] < 0.1 * vm.max() and vm[-1] < 0.1 * vm.max()
    assert np.allclose(xs[-1], GOAL, atol=1e-6)


def test_durations_scale_with_speed():
    person = make_participants(1, seed=1)[0]
    d = {s: person.reach_duration(s) for s in ('fast', 'normal', 'slow')}
    assert d['fast'] < d['normal'] < d['slow']
    cfg = person.config
    assert cfg.normal_duration_range_s[0] * cfg.speed_factor_range[0] <= d['normal'] \
        <= cfg.normal_duration_range_s[1] * cfg.speed_factor_range[1]


def test_reaction_delays_lie_in_the_configured_range():
    cfg = PartnerConfig.load()
    lo, hi = cfg.reaction_delay_range_s
    people = make_participants(20, seed=9)
    delays = [p.reaction_delay_s for p in people]
    assert all(lo <= d <= hi for d in delays) and np.std(delays) > 0
    for person in people[:5]:
        partner = Partner(_quiet(person), 'normal', 'lead', goal=GOAL, pause_s=0.5)
        ts, xs = _run(partner, 4.0)
        moved = np.linalg.norm(xs - xs[0], axis=1) > 1e-4
        first = ts[np.argmax(moved)]
        assert 0.5 + lo <= first <= 0.5 + hi + 0.2


def test_follow_mode_reacts_to_robot_motion_after_the_delay():
    person = _quiet(make_participants(1, seed=2)[0])
    robot_start = 1.0

    def robot(t):  # robot hand moves forward from t=1 s
        s = np.clip((t - robot_start) / 3.0, 0, 1)
        return np.array([0.18, -0.27, -0.35]) + s * (np.array([0.40, -0.22, -0.12])
                                                     - np.array([0.18, -0.27, -0.35]))
    partner = Partner(person, 'normal', 'follow')
    ts, xs = _run(partner, 8.0, robot)
    moved = np.linalg.norm(xs - xs[0], axis=1) > 1e-9
    first = ts[np.argmax(moved)]
    seen = np.array([np.linalg.norm(robot(t) - robot(0.0)) for t in ts])
    t_seen = ts[np.argmax(seen > person.config.motion_threshold_m)]
    assert t_seen + person.reaction_delay_s <= first \
        <= t_seen + person.reaction_delay_s + 2 / RATE
    contact = robot(10.0) + np.asarray(person.config.contact_offset_xyz)
    assert np.linalg.norm(xs[-1] - contact) < 0.01


@pytest.mark.parametrize('mode', ['lead', 'follow'])
def test_none_speed_has_no_movement_beyond_noise(mode):
    person = make_participants(1, seed=3)[0]
    partner = Partner(person, 'none', mode, goal=GOAL)
    robot = (lambda t: np.array([0.2 + 0.05 * t, -0.25, -0.3])) if mode == 'follow' else None
    ts, xs = _run(partner, 10.0, robot)
    drift = np.linalg.norm(xs - person.rest_hand, axis=1)
    assert drift.max() < 0.005 + 5 * person.noise_std_m
    assert np.linalg.norm(xs.mean(0) - person.rest_hand) < 0.003


def test_dropouts_give_nan_rows():
    from dataclasses import replace
    person = replace(make_participants(1, seed=3)[0], dropout_probability=0.3)
    ts, xs = _run(Partner(person, 'normal', 'lead', goal=GOAL), 10.0)
    rows = np.isnan(xs).any(axis=1)
    assert np.all(np.isnan(xs[rows])) and 0.15 < rows.mean() < 0.45


def test_same_seed_same_participants():
    assert make_participants(3, 5) == make_participants(8, 5)[:3]
