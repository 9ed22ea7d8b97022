"""Robot model and protocols: shapes, info, and a learnable human-robot relation."""
import numpy as np
import pytest

from bip_ros.sim.protocol import (OpenLoopPolicy, Simulator, bip_test_partners,
                                  run_interaction, static_test_set, training_set)


@pytest.fixture(scope='module')
def sim():
    return Simulator.load()


@pytest.fixture(scope='module')
def demos(sim):
    return training_set(seed=0, sim=sim)


def test_rest_pressures_give_a_hanging_arm(sim):
    x, y, z = sim.robot.rest_hand
    assert 0.05 < x < 0.25 and -0.35 < y < -0.15 and -0.45 < z < -0.2


def test_handshake_pressures_reach_targets_in_front_within_limits(sim):
    for target in [(0.33, -0.30, -0.24), (0.46, -0.16, -0.04), (0.40, -0.22, -0.12)]:
        p = sim.robot.handshake_pressures(target)
        assert np.all(p >= sim.muscles.min_pa) and np.all(p <= sim.muscles.max_pa)
        assert np.linalg.norm(sim.robot.hand_position(p) - target) < 0.005


def test_hand_position_is_vectorised(sim):
    p = np.tile(sim.muscles.rest_pa, (4, 1))
    assert sim.robot.hand_position(p).shape == (4, 3)
    assert np.allclose(sim.robot.hand_position(p)[2], sim.robot.hand_position(p[0]))


def test_training_set_has_108_demonstrations_with_expected_streams(demos, sim):
    assert len(demos) == 108
    keys = {(d.info['trajectory_id'], d.info['participant'], d.info['repetition'])
            for d in demos}
    assert len(keys) == 108
    assert {d.info['kind'] for d in demos} == {'training'}
    for d in demos:
        assert d.hand.shape == (300, 3) and d.reference.shape == (100, 27)
        assert d.state.shape == (1000, 27) and d.muscle_names == list(sim.muscles.names)
        assert set(d.info) >= {'participant', 'trajectory_id', 'repetition', 'speed', 'kind'}


def test_open_loop_references_are_linear_ramps_with_some_constant_muscles(demos, sim):
    ref = demos[0].reference
    assert np.allclose(ref[0], sim.muscles.rest_pa)
    constant = np.ptp(ref, axis=0) == 0
    assert 0 < constant.sum() < 27
    second_diff = np.diff(ref[12:38], 2, axis=0)  # inside the 1..4 s ramp
    assert np.abs(second_diff).max() < 1e-6 * np.abs(ref).max()


def test_measured_pressures_track_the_reference(demos):
    d = demos[5]
    final_ref, final_state = d.reference[-1], d.state[-100:].mean(0)
    assert np.abs(final_state - final_ref).max() < 5e3


def test_human_end_point_follows_the_robot_end_point(demos, sim):
    robot_end = np.array([sim.robot.hand_position(d.state[-100:].mean(0)) for d in demos])
    human_end = np.array([np.nanmean(d.hand[-30:], 0) for d in demos])
    human_start = np.array([np.nanmean(d.hand[:15], 0) for d in demos])
    for axis in range(3):
        assert np.corrcoef(robot_end[:, axis], human_end[:, axis])[0, 1] > 0.9
    assert np.all(np.linalg.norm(human_end - human_start, axis=1) > 0.2)
    assert np.ptp(robot_end[:, 0]) > 0.1 and np.ptp(robot_end[:, 2]) > 0.15


def test_static_test_set_pairs_new_end_points_with_speeds(sim):
    recs = static_test_set(seed=0, n_new=1, n_repetitions=1, sim=sim)
    assert len(recs) == 4 * 4
    assert {r.info['speed'] for r in recs} == {'fast', 'normal', 'slow', 'none'}
    assert {r.info['trained_participant'] for r in recs} == {'true', 'false'}
    still = [r for r in recs if r.info['speed'] == 'none']
    assert all(np.ptp(r.hand, axis=0).max() < 0.03 for r in still)


def test_a_closed_loop_policy_sees_the_hand_samples_so_far(sim):
    seen = []

    def policy(t, hand_t, hand):
        assert hand_t.shape[0] == hand.shape[0] and np.all(hand_t <= t + 1e-9)
        seen.append(hand_t.shape[0])
        return sim.muscles.rest_pa

    partner, info = bip_test_partners(seed=0, n_trained=1, n_new=0, speeds=('fast',),
                                      n_repetitions=1)[0]
    rec = run_interaction(partner, policy, 2.0, sim=sim, infos=[info])
    assert seen == sorted(seen) and seen[0] == 1 and len(seen) == 20
    assert rec.info['mode'] == 'lead' and rec.hand.shape == (60, 3)


def test_open_loop_policy_interpolates_linearly():
    pol = OpenLoopPolicy(np.zeros(2), np.array([1.0, 2.0]), t_start=1.0, ramp_s=2.0)
    assert np.allclose(pol(0.0), 0) and np.allclose(pol(2.0), [0.5, 1.0])
    assert np.allclose(pol(5.0), [1.0, 2.0])
