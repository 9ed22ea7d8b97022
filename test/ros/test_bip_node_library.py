"""bip_node with a model file of several primitives: it recognises which one the partner
performs, publishes bip/interaction, keeps the robot at rest until it commits, and is ready for
the next interaction without a restart (in-process, with the smoother)."""
from __future__ import annotations

import time

import numpy as np
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from geometry_msgs.msg import PointStamped
from trajectory_msgs.msg import JointTrajectory

from node_harness import NodeRig
from bip_ros.core.library import PrimitiveLibrary
from bip_ros.core.model import BipModel
from bip_ros.ros.convert import now_sec, sec_to_stamp
from bip_ros.ros.nodes.bip_node import BipNode
from bip_ros.ros.nodes.smoother import Smoother
from bip_ros.ros.qos import COMMAND_QOS, LATCHED_QOS, RELIABLE_QOS, SENSOR_QOS
from bip_ros.sim import protocol
from bip_ros.sim.repertoire import interaction_kind

NAMES = ('handshake', 'fist_bump', 'high_five')


@pytest.fixture(scope='module')
def library_path(tmp_path_factory):
    """Three primitives, each an untuned model of 36 short simulated demonstrations."""
    sim = protocol.Simulator.load(0)
    models = {}
    for name in NAMES:
        recs = protocol.training_set(0, n_trajectories=12, n_participants=3, n_repetitions=1,
                                     sim=sim, interaction=name, duration_s=8.0)
        muscles = list(recs[0].muscle_names)
        models[name] = BipModel.train(
            [r.to_array() for r in recs], slice(0, 3),
            dof_names=['hand_x', 'hand_y', 'hand_z'] + muscles,
            units=['m'] * 3 + ['Pa'] * len(muscles), sample_rate_hz=30.0,
            info={'interaction': name})
    return PrimitiveLibrary.of(models).save(tmp_path_factory.mktemp('lib') / 'lib3.npz')


class Rig(NodeRig):
    def __init__(self, path):
        self.bip = BipNode(parameter_overrides=[Parameter('model_path', value=str(path))])
        self.smoother = Smoother()
        super().__init__(self.bip, self.smoother, name='bip_library_test', count_crashes=True)
        n = self.node
        self.hand_pub = n.create_publisher(PointStamped, '/human/right_hand', SENSOR_QOS)
        self.tracking_pub = n.create_publisher(Bool, '/human/tracking', LATCHED_QOS)
        self.active, self.inter, self.traj, self.refs = [], [], [], []
        n.create_subscription(Bool, '/bip/active', lambda m: self.active.append(m.data),
                              LATCHED_QOS)
        n.create_subscription(JointState, '/bip/interaction',
                              lambda m: self.inter.append((time.monotonic(), m)), RELIABLE_QOS)
        n.create_subscription(JointTrajectory, '/bip/trajectory',
                              lambda m: self.traj.append(time.monotonic()), COMMAND_QOS)
        n.create_subscription(JointState, '/pam/reference',
                              lambda m: self.refs.append((time.monotonic(),
                                                          np.array(m.position))), RELIABLE_QOS)

    def stream(self, seconds, source):
        t0 = time.monotonic()
        k = 0
        while time.monotonic() < t0 + seconds:
            t = time.monotonic() - t0
            if t >= k / 30.0:
                y = source(t)
                msg = PointStamped()
                msg.header.stamp = sec_to_stamp(now_sec(self.node))
                msg.header.frame_id = 'base_link'
                msg.point.x, msg.point.y, msg.point.z = (float(v) for v in y)
                self.hand_pub.publish(msg)
                k += 1
            self.spin(0.003)


def _committed(msgs):
    for t, m in msgs:
        if max(m.effort, default=0.0) == 1.0:
            return t, m.name[list(m.effort).index(1.0)]
    return None, None


@pytest.fixture(scope='module')
def streams():
    """A trained participant following the robot to a new end point of each interaction (the
    demonstrations' protocol): recorded hand streams at 30 Hz. Recognition of new partners is
    measured by bench/recognition.py; this test is about the node."""
    sim = protocol.Simulator.load(0)
    out = {}
    for name in NAMES:
        rec = protocol.static_test_set(0, n_trained=1, n_new=0, speeds=('normal',),
                                       n_repetitions=1, cross=True, sim=sim, interaction=name,
                                       end_points=interaction_kind(name).static_test_end_points[:1],
                                       duration_s=6.0)[0]
        out[name] = rec.hand
    return out


def test_three_interactions_in_sequence_each_recognised_robot_at_rest_before_commit(
        make_rig, library_path, streams):
    rig = make_rig(library_path, cls=Rig)
    rig.tracking_pub.publish(Bool(data=True))
    rig.spin(0.3)
    assert rig.bip.pub_interaction is not None
    rest = rig.smoother.muscles.rest_pa
    order = ('fist_bump', 'high_five', 'handshake')
    for name in order:
        hand = streams[name]
        since = time.monotonic()
        rig.stream(hand.shape[0] / 30.0, lambda t: hand[min(int(t * 30.0), hand.shape[0] - 1)])
        msgs = [(t, m) for t, m in rig.inter if t >= since]
        assert msgs and list(msgs[-1][1].name) == list(NAMES)
        assert all(abs(sum(m.position) - 1.0) < 1e-6 for _, m in msgs)
        t_commit, chosen = _committed(msgs)
        assert chosen == name
        traj = [t for t in rig.traj if t >= since]
        assert traj and min(traj) >= t_commit - 1e-3        # no trajectory before the commit
        before = [r for t, r in rig.refs if since <= t < t_commit]
        assert before and max(np.abs(r - rest).max() for r in before) < 1.0   # Pa: at rest
        # the interaction ends (tracking lost) and the node is ready for the next one
        rig.tracking_pub.publish(Bool(data=False))
        rig.spin(0.5)
        assert rig.active[-1] is False
        # ... once the robot is back at rest
        assert rig.spin(30.0, lambda: bool(rig.refs)
                        and np.abs(rig.refs[-1][1] - rest).max() < 1.0)
        rig.tracking_pub.publish(Bool(data=True))
        rig.spin(0.3)
    assert rig.bip.interactions == len(order)
