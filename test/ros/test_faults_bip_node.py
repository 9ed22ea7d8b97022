"""bip_node fault injection, in-process with the smoother on one executor: every bad-input
class on /human/right_hand dropped and counted in /diagnostics (and the node still works
afterwards), tracking dropout mid-reach (silence and /human/tracking False) ends the
interaction, the smoother glides to rest within its rate limit, and the next reach after
tracking returns starts a clean interaction. Counts are printed with ``pytest -s``."""
from __future__ import annotations

import math
import time

import numpy as np
import pytest

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from node_harness import FaultSummary, NodeRig
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from trajectory_msgs.msg import JointTrajectory

from bip_ros.ros.convert import (now_sec, phase_values, sec_to_stamp, stamp_to_sec,
                                 trajectory_arrays)
from bip_ros.ros.qos import COMMAND_QOS, LATCHED_QOS, RELIABLE_QOS, SENSOR_QOS
from bip_ros.ros.nodes.bip_node import BipNode
from bip_ros.ros.nodes.smoother import Smoother
from bip_ros.sim.partner import Partner, PartnerConfig, lead_goal, make_participants

SUMMARY = FaultSummary()
HAND_HZ = 30.0


@pytest.fixture(scope='module', autouse=True)
def ros(ros_context):
    yield
    SUMMARY.print_table('bip_node (+ smoother)')


class Rig(NodeRig):
    """bip_node + smoother + a test node (hand and tracking publishers, recorders of every
    output); ``spin`` counts exceptions that escape a callback as crashes."""

    def __init__(self):
        self.bip = BipNode()
        self.smoother = Smoother()
        super().__init__(self.bip, self.smoother, name='bip_faults_test', count_crashes=True)
        self.m = self.bip.muscles
        n = self.node
        self.hand_pub = n.create_publisher(PointStamped, '/human/right_hand', SENSOR_QOS)
        self.tracking_pub = n.create_publisher(Bool, '/human/tracking', LATCHED_QOS)
        self.active, self.phase, self.traj, self.refs, self.diag = [], [], [], [], []
        n.create_subscription(Bool, '/bip/active',
                              lambda m: self.active.append((time.monotonic(), m.data)),
                              LATCHED_QOS)
        n.create_subscription(JointState, '/bip/phase',
                              lambda m: self.phase.append((time.monotonic(), phase_values(m))),
                              RELIABLE_QOS)
        n.create_subscription(JointTrajectory, '/bip/trajectory',
                              lambda m: self.traj.append((time.monotonic(),
                                                          trajectory_arrays(m)[1])),
                              COMMAND_QOS)
        n.create_subscription(JointState, '/pam/reference',
                              lambda m: self.refs.append((stamp_to_sec(m.header.stamp),
                                                          np.array(m.position))),
                              RELIABLE_QOS)
        n.create_subscription(DiagnosticArray, '/diagnostics', self.diag.append,
                              RELIABLE_QOS)
        self.injected = 0
        cfg = PartnerConfig.load()
        self.person = make_participants(1, 0, cfg)[0]
        self.goal = lead_goal(cfg, np.random.default_rng(1))
        self.rest_hand = self.person.rest_hand

    # -------------------------------------------------------------- helpers
    def now(self):
        return now_sec(self.node)

    def hand(self, xyz, stamp=None, frame='base_link'):
        msg = PointStamped()
        msg.header.stamp = sec_to_stamp(self.now() if stamp is None else stamp)
        msg.header.frame_id = frame
        msg.point.x, msg.point.y, msg.point.z = (float(v) for v in xyz)
        return msg

    def stream(self, seconds, source, until=None, bad_every=0):
        """Publish ``source(t)`` (None: publish nothing) at 30 Hz for ``seconds`` or until
        ``until()``; every ``bad_every``-th sample is preceded by a NaN one."""
        t0 = time.monotonic()
        k = 0
        while time.monotonic() < t0 + seconds:
            t = time.monotonic() - t0
            if t >= k / HAND_HZ:
                y = source(t)
                if y is not None:
                    if bad_every and k % bad_every == 0:
                        self.hand_pub.publish(self.hand((math.nan, 0.0, 0.0)))
                        self.injected += 1
                    self.hand_pub.publish(self.hand(y))
                k += 1
            if self.spin(0.003, until) and until is not None:
                return True
        return until() if until is not None else True

    def reach(self, seed):
        """A fresh lead-mode reach of the test participant (fast), t from its start."""
        p = Partner(self.person, 'fast', 'lead', goal=self.goal, seed=seed)
        return lambda t: p.sample(t)

    def still(self, t):
        return self.rest_hand

    def trajectory_violations(self, since=0.0):
        return sum(int(not np.all(np.isfinite(p)) or np.any(p < self.m.min_pa - 1e-6)
                       or np.any(p > self.m.max_pa + 1e-6)) for t, p in self.traj if t >= since)

    def reference_violations(self, since_stamp=0.0):
        """References outside the limits or moving faster than the smoother's rate limit."""
        s, m = self.smoother, self.m
        refs = [(t, p) for t, p in self.refs if t >= since_stamp]
        bad = sum(int(np.any(p < m.min_pa - 1e-6) or np.any(p > m.max_pa + 1e-6)) for _, p in refs)
        lim = s.limiter.max_rate_pa_s
        for (t0, p0), (t1, p1) in zip(refs, refs[1:]):
            dt = min(t1 - t0, s.limiter.max_dt_s)
            # header stamps are read a moment after the limiter's monotonic dt: allow 2 %
            if dt > 0 and np.any(np.abs(p1 - p0) > 1.02 * lim * dt + 1.0):
                bad += 1
        return bad

    def diag_values(self, status_name):
        for arr in reversed(self.diag):
            for st in arr.status:
                if st.name == status_name:
                    return {kv.key: kv.value for kv in st.values}
        return {}


@pytest.fixture
def rig(make_rig):
    r = make_rig(cls=Rig)
    r.tracking_pub.publish(Bool(data=True))
    r.spin(0.3)
    return r


def test_bad_hand_inputs_are_dropped_counted_and_the_node_still_works(rig):
    b = rig.bip
    rig.stream(0.5, rig.still)
    assert b.accepted > 5 and not b.active, b.drops.counts
    base = dict(b.drops.counts)
    rest = rig.rest_hand
    now = rig.now()
    cases = {
        'nonfinite': [rig.hand((math.nan, rest[1], rest[2])), rig.hand((rest[0], math.inf,
                                                                        rest[2])),
                      rig.hand((rest[0], rest[1], -math.inf))],
        'range': [rig.hand((10.0, rest[1], rest[2])), rig.hand((rest[0], rest[1], -5.0)),
                  rig.hand((1e300, 1e300, 1e300))],
        'frame': [rig.hand(rest, frame='camera_link')],
        'future': [rig.hand(rest, stamp=now + 5.0), rig.hand(rest, stamp=now + 1e6)],
        'stale': [rig.hand(rest, stamp=now - 5.0), rig.hand(rest, stamp=0.0)],
    }
    for msgs in cases.values():
        for msg in msgs:
            rig.hand_pub.publish(msg)
            rig.injected += 1
            rig.spin(0.02)
    # out of order and duplicate: after an accepted stamp t1, an older one and t1 again
    t1 = rig.now()
    rig.hand_pub.publish(rig.hand(rest, stamp=t1))
    rig.spin(0.03)
    for stamp in (t1 - 0.01, t1):
        rig.hand_pub.publish(rig.hand(rest, stamp=stamp))
        rig.injected += 1
        rig.spin(0.03)
    cases['out_of_order'] = cases['duplicate'] = [None]
    # flood: valid samples straight into the callback at ~3000 Hz (100x the tracker's 30 Hz,
    # 10x the guard's max_rate_hz) for 1 s
    guard = b.hand_input.guard
    allowed0, t0, n_flood = guard.allowed, time.monotonic(), 0
    while time.monotonic() < t0 + 1.0:
        for _ in range(30):
            try:
                b._on_hand(rig.hand(rest))
            except Exception:  # noqa: BLE001
                rig.crashes += 1
            n_flood += 1
        rig.spin(0.01)
    elapsed = time.monotonic() - t0
    passed = guard.allowed - allowed0
    rig.injected += n_flood
    cases['flood'] = [None]
    rig.spin(1.3, until=lambda: int(rig.diag_values('bip_node: inputs').get('drops total', 0))
             >= b.drops.total)
    values = rig.diag_values('bip_node: inputs')
    counts = b.drops.counts
    print(f'\nbip_node drops {counts}; flood {n_flood} in {elapsed:.2f} s, {passed} passed the '
          f'guard; /diagnostics input values {values}')
    for reason in cases:
        key = f'/human/right_hand:{reason}'
        assert counts.get(key, 0) - base.get(key, 0) >= (len(cases[reason])
                                                        if reason != 'flood' else 1), reason
        assert int(values.get(f'drops {key}', 0)) >= counts[key] - 30, reason
    assert passed <= b.p['max_rate_hz'] * elapsed + 30 + 1       # rate + burst
    assert int(values['drops total']) >= sum(len(v) for k, v in cases.items()
                                             if k not in ('out_of_order', 'duplicate', 'flood'))
    assert not b.active, 'garbage started an interaction'
    # the node still works: a reach with a NaN before every 5th sample starts an interaction,
    # is assimilated (phase rises) and yields trajectories within the limits
    accepted0, t_reach = b.accepted, time.monotonic()
    rig.stream(4.0, rig.reach(seed=3), bad_every=5,
               until=lambda: b.active and len(rig.traj) >= 4 and b.filter.phase > 0.5)
    print(f'after the garbage: {b.accepted - accepted0} accepted, phase {b.filter.phase:.3f}, '
          f'{len(rig.traj)} trajectories, crashes {rig.crashes}')
    assert b.active and b.interactions == 1
    assert b.accepted - accepted0 > 20 and b.filter.phase > 0.5
    assert len(rig.traj) >= 4
    viol = rig.trajectory_violations(t_reach)
    SUMMARY.add('bip_node: bad /human/right_hand + flood', rig.injected,
                b.drops.total - sum(base.values()), rig.crashes, viol)
    assert rig.crashes == 0 and viol == 0


@pytest.mark.parametrize('how', ['silence', 'tracking_false'])
def test_tracking_dropout_mid_reach_ends_safely_and_the_next_reach_starts_clean(rig, how):
    b, s, m = rig.bip, rig.smoother, rig.m
    rig.stream(1.0, rig.still)
    # reach until the interaction is well under way and the smoother follows it
    assert rig.stream(4.0, rig.reach(seed=5),
                      until=lambda: b.active and b.filter.phase > 0.45 and s.mode == 'follow'
                      and len(rig.traj) >= 3), (b.active, b.filter.phase, s.mode)
    dev = float(np.max(np.abs(rig.refs[-1][1] - m.rest_pa)))
    phase_at_loss = b.filter.phase
    t_loss, stamp_loss = time.monotonic(), rig.now()
    if how == 'tracking_false':
        rig.tracking_pub.publish(Bool(data=False))
        bound = 0.2                                   # a latched message on one executor
        # the tracker keeps sending (a bridge that still sees something): ignored while lost
        src = rig.reach(seed=5)
        ended = rig.stream(bound + 1.0, lambda t: src(t + 2.0), until=lambda: not b.active)
    else:
        bound = b.p['tracking_timeout_s'] + 0.05 + 0.1   # timeout + supervise tick + slack
        ended = rig.spin(bound + 1.0, until=lambda: not b.active)
    t_end = time.monotonic() - t_loss
    assert ended, 'the interaction did not end on tracking loss'
    assert rig.spin(1.0, until=lambda: rig.active and rig.active[-1][1] is False)
    n_traj_end = len(rig.traj)
    # the smoother glides back to rest within its rate limit
    at_rest = rig.spin(6.0, until=lambda: rig.refs and rig.refs[-1][0] > stamp_loss and
                       np.allclose(rig.refs[-1][1], m.rest_pa, atol=1000.0))
    t_rest = time.monotonic() - t_loss
    print(f'\n{how}: phase {phase_at_loss:.3f}, max |ref - rest| {dev:.0f} Pa at the loss; '
          f'interaction ended after {t_end:.3f} s (bound {bound:.2f} s); reference at rest '
          f'after {t_rest:.2f} s; smoother {s.mode!r}')
    assert t_end <= bound
    assert at_rest and s.mode.startswith('rest')
    assert len(rig.traj) <= n_traj_end + 1            # no trajectories once ended
    # tracking returns with the hand back at rest: the next reach starts a clean interaction
    if how == 'tracking_false':
        rig.tracking_pub.publish(Bool(data=True))
    rig.stream(1.0, rig.still)
    assert not b.active
    n_phase = len(rig.phase)
    t_next = time.monotonic()
    assert rig.stream(4.0, rig.reach(seed=6),
                      until=lambda: b.active and len(rig.phase) > n_phase + 10
                      and s.mode == 'follow')
    first = rig.phase[n_phase][1]
    print(f'next interaction: #{b.interactions}, first phase {first[0]:.3f}, now '
          f'{b.filter.phase:.3f}; smoother {s.mode!r}')
    assert b.interactions == 2
    assert first[0] < 0.25                           # the filter was reset, not resumed
    assert b.filter.phase > first[0]
    viol = rig.trajectory_violations() + rig.reference_violations()
    SUMMARY.add(f'bip_node+smoother: dropout ({how})', 1, 0, rig.crashes, viol)
    assert rig.crashes == 0 and viol == 0
    assert t_next - t_loss < 20.0
