"""The simulator's interactions (sim.repertoire): distinct hand paths and robot postures,
labelled training sets, and the handshake unchanged when no interaction is named."""
import numpy as np
import pytest

from bip_ros.sim import protocol
from bip_ros.sim.partner import (Partner, PartnerConfig, lead_goal, make_participants,
                                 partner_from_dict, partner_to_dict)
from bip_ros.sim.repertoire import INTERACTIONS, interaction_kind


@pytest.fixture(scope='module')
def sim():
    return protocol.Simulator.load(0)


def test_three_interactions_with_separated_boxes():
    assert INTERACTIONS[0] == 'handshake' and len(INTERACTIONS) >= 3
    cfg = PartnerConfig.defaults()
    rng = np.random.default_rng(3)
    goals = {n: np.array([lead_goal(cfg, rng, n) for _ in range(200)]) for n in INTERACTIONS}
    # heights: every handshake below every fist bump below every high five
    assert goals['handshake'][:, 2].max() < goals['fist_bump'][:, 2].min() - 0.1
    assert goals['fist_bump'][:, 2].max() < goals['high_five'][:, 2].min() - 0.1
    for n in INTERACTIONS:
        ends = interaction_kind(n).training_end_points
        assert ends.shape == (12, 3)


def test_handshake_is_the_unchanged_default():
    np.testing.assert_array_equal(protocol.TRAINING_END_POINTS,
                                  interaction_kind('handshake').training_end_points)
    cfg = PartnerConfig.defaults()
    a = lead_goal(cfg, np.random.default_rng(1))
    b = np.random.default_rng(1).uniform(cfg.lead_goal_min_xyz, cfg.lead_goal_max_xyz)
    np.testing.assert_array_equal(a, b)
    pairs = protocol.bip_test_partners(n_trained=1, n_new=0, speeds=('normal',),
                                       n_repetitions=1)
    assert 'interaction' not in pairs[0][1]


def test_unknown_interaction_is_refused():
    person = make_participants(1, 0, PartnerConfig.defaults())[0]
    with pytest.raises(ValueError, match='interaction'):
        Partner(person, 'normal', 'lead', goal=np.zeros(3), interaction='wave')


def test_partner_description_round_trips_the_interaction():
    person = make_participants(1, 0, PartnerConfig.defaults())[0]
    p = Partner(person, 'fast', 'lead', goal=np.array([0.5, -0.05, 0.1]),
                interaction='fist_bump')
    q = partner_from_dict(partner_to_dict(p))
    assert q.interaction == 'fist_bump'
    old = partner_to_dict(p)
    del old['interaction']                 # a description written before interactions
    assert partner_from_dict(old).interaction == 'handshake'


def test_labelled_training_sets_reach_distinct_end_points(sim):
    ends, postures = {}, {}
    for name in INTERACTIONS:
        recs = protocol.training_set(0, n_trajectories=2, n_participants=1, n_repetitions=1,
                                     sim=sim, interaction=name, labelled=True,
                                     duration_s=6.0)
        assert all(r.info['interaction'] == name for r in recs)
        want = interaction_kind(name).training_end_points[:2]
        robot = np.array([sim.robot.hand_position(r.state[-1]) for r in recs])
        np.testing.assert_allclose(robot, want, atol=0.01)
        ends[name] = np.array([r.hand[-1] for r in recs])
        postures[name] = np.array([r.state[-1] for r in recs])
    for a in INTERACTIONS:
        for b in INTERACTIONS:
            if a < b:
                assert np.linalg.norm(ends[a][:, None] - ends[b][None], axis=-1).min() > 0.1
                gap = np.abs(postures[a][:, None] - postures[b][None]).max(-1).min()
                assert gap > 2e4          # Pa: the robot's responses differ too


def test_unlabelled_default_set_has_no_label(sim):
    recs = protocol.training_set(0, n_trajectories=1, n_participants=1, n_repetitions=1,
                                 sim=sim, duration_s=3.0)
    assert 'interaction' not in recs[0].info
