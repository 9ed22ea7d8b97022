"""bip_node publishes feasible trajectories (issue 13): no /bip/trajectory sample outside the
reachable set over a whole reach, and /bip/trajectory_std beside it (same stamps and times,
its own values: the trajectory message is never overwritten by the std one)."""
from __future__ import annotations

import time

import numpy as np
from geometry_msgs.msg import PointStamped
from node_harness import NodeRig
from std_msgs.msg import Bool
from trajectory_msgs.msg import JointTrajectory

from bip_ros.core.feasible import ReachableSet, outside_mask
from bip_ros.ros.convert import now_sec, sec_to_stamp, stamp_to_sec, trajectory_arrays
from bip_ros.ros.nodes.bip_node import BipNode
from bip_ros.ros.qos import LATCHED_QOS, OBSERVER_QOS, RELIABLE_QOS, SENSOR_QOS
from bip_ros.sim.partner import Partner, PartnerConfig, lead_goal, make_participants


class Rig(NodeRig):
    def __init__(self):
        self.bip = BipNode()
        super().__init__(self.bip, name='bip_feasible_test')
        n = self.node
        self.hand_pub = n.create_publisher(PointStamped, '/human/right_hand', SENSOR_QOS)
        self.tracking_pub = n.create_publisher(Bool, '/human/tracking', LATCHED_QOS)
        self.traj, self.std = [], []
        n.create_subscription(JointTrajectory, '/bip/trajectory', lambda m: self.traj.append(
            (stamp_to_sec(m.header.stamp), *trajectory_arrays(m))), OBSERVER_QOS)
        n.create_subscription(JointTrajectory, '/bip/trajectory_std', lambda m: self.std.append(
            (stamp_to_sec(m.header.stamp), *trajectory_arrays(m))), RELIABLE_QOS)

    def hand(self, xyz):
        msg = PointStamped()
        msg.header.stamp = sec_to_stamp(now_sec(self.node))
        msg.header.frame_id = 'base_link'
        msg.point.x, msg.point.y, msg.point.z = (float(v) for v in xyz)
        return msg


def test_published_trajectories_are_feasible_with_their_std_beside(make_rig):
    rig = make_rig(cls=Rig)
    rig.tracking_pub.publish(Bool(data=True))
    rig.spin(0.3)
    cfg = PartnerConfig.load()
    person = make_participants(1, 0, cfg)[0]
    partner = Partner(person, 'fast', 'lead', goal=lead_goal(cfg, np.random.default_rng(1)),
                      seed=3)
    t0, k = time.monotonic(), 0
    while time.monotonic() < t0 + 4.0:
        t = time.monotonic() - t0
        if t >= k / 30.0:
            rig.hand_pub.publish(rig.hand(partner.sample(t)))
            k += 1
        rig.spin(0.003)
    rig.spin(0.3)
    m = rig.bip.muscles
    assert rig.bip.interactions == 1 and len(rig.traj) >= 5
    reach = ReachableSet.load(m)
    bad = total = 0
    prev = None
    for stamp, times, pos in rig.traj:
        anchor = m.rest_pa if prev is None else np.array(
            [np.interp(stamp - prev[0], prev[1], prev[2][:, j]) for j in range(m.n)])
        mask = outside_mask(times, pos, reach, anchor, float(times[0]))
        bad += int(mask.sum())
        total += mask.size
        prev = (stamp, times, pos)
    print(f'\n{bad} / {total} samples outside; re-anchored on /pam/reference '
          f'{rig.bip.shaper.reanchored} times')
    assert total > 1000 and bad == 0
    np.testing.assert_allclose(rig.traj[0][2][0], m.rest_pa, atol=1.0)   # starts from rest
    by_stamp = {s: (t, p) for s, t, p in rig.std}
    matched = [(by_stamp[s], (t, p)) for s, t, p in rig.traj if s in by_stamp]
    assert len(matched) >= len(rig.traj) - 1
    for (st, sp), (tt, tp) in matched:
        np.testing.assert_allclose(st, tt)
        assert np.all(sp >= 0) and np.all(sp < 2e5)
        assert np.all(tp >= m.min_pa - 1.0) and not np.allclose(sp, tp)
