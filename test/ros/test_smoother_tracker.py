"""smoother (glide to rest, rate limit, trajectory validation) and tracker_bridge (UDP input,
static transform, 30 Hz output, staleness), in-process with one executor."""
from __future__ import annotations

import socket
import struct
import time

import numpy as np
import pytest

from geometry_msgs.msg import PointStamped
from node_harness import FaultSummary, spin
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from trajectory_msgs.msg import JointTrajectory

from bip_ros.io.tracker import StaticTransform, parse_udp
from bip_ros.ros.convert import joint_trajectory, now_sec, sec_to_stamp, stamp_to_sec
from bip_ros.ros.qos import COMMAND_QOS, LATCHED_QOS, RELIABLE_QOS, SENSOR_QOS
from bip_ros.ros.nodes.smoother import Smoother
from bip_ros.ros.nodes.tracker_bridge import TrackerBridge

SUMMARY = FaultSummary()


@pytest.fixture(scope='module', autouse=True)
def ros(ros_context):
    yield
    SUMMARY.print_table('smoother + tracker_bridge')


@pytest.fixture
def smoother_rig(make_rig):
    s = Smoother()
    rig = make_rig(s, name='smoother_test')
    node = rig.node
    refs = []
    node.create_subscription(JointState, '/pam/reference',
                             lambda m: refs.append((stamp_to_sec(m.header.stamp),
                                                    np.array(m.position))), RELIABLE_QOS)
    pubs = {'traj': node.create_publisher(JointTrajectory, '/bip/trajectory', COMMAND_QOS),
            'active': node.create_publisher(Bool, '/bip/active', LATCHED_QOS),
            'tracking': node.create_publisher(Bool, '/human/tracking', LATCHED_QOS)}
    return s, node, pubs, refs, rig.ex


def _trajectory(node, names, values, duration=3.0):
    times = np.linspace(0.0, duration, 10)
    pos = np.tile(values, (times.size, 1))
    return joint_trajectory(names, times, pos, node.get_clock().now().to_msg())


def _max_rate_ratio(s, refs):
    """Largest |dp/dt| between consecutive references over the smoother's rate limit (dt from
    the header stamps, which are read a moment after the limiter's monotonic dt: allow 2 %)."""
    worst = 0.0
    lim = s.limiter.max_rate_pa_s
    for (t0, p0), (t1, p1) in zip(refs, refs[1:]):
        dt = min(t1 - t0, s.limiter.max_dt_s)
        if dt > 0:
            worst = max(worst, float(np.max(np.abs(p1 - p0) / (lim * dt))))
    return worst


def _record_limiter(s):
    """Wrap the smoother's limiter: a list that gets each tick's largest |change| over the
    rate limit times the dt the limiter itself was given (capped as the limiter caps it)."""
    lim, apply, ratios = s.limiter, s.limiter.apply, []

    def recording(target, dt):
        before = lim.output.copy()
        out = apply(target, dt)
        used = min(dt, lim.max_dt_s)
        if used > 0:
            ratios.append(float(np.max(np.abs(out - before) / (lim.max_rate_pa_s * used))))
        return out
    lim.apply = recording
    return ratios


def test_smoother_follows_then_glides_to_rest_when_inactive_within_the_rate_limit(smoother_rig):
    s, node, pubs, refs, ex = smoother_rig
    m = s.muscles
    high = np.minimum(m.rest_pa + 200000.0, m.max_pa)
    pubs['active'].publish(Bool(data=True))
    pubs['tracking'].publish(Bool(data=True))
    end = time.monotonic() + 3.0
    while time.monotonic() < end:
        pubs['traj'].publish(_trajectory(node, m.names, high))
        spin(ex, 0.3)
    assert s.mode == 'follow'
    assert np.allclose(refs[-1][1], high, atol=5000.0), refs[-1][1] - high
    n_follow = len(refs)
    pubs['active'].publish(Bool(data=False))
    spin(ex, 3.0)
    assert s.mode == 'rest: not active'
    assert np.allclose(refs[-1][1], m.rest_pa, atol=1000.0)
    ratio = _max_rate_ratio(s, refs)
    glide = refs[n_follow - 1:]
    print(f'\nsmoother: {len(refs)} references; max rate / limit = {ratio:.3f}; glide to rest '
          f'{len(glide)} ticks')
    assert ratio <= 1.02
    assert all(np.all(p >= m.min_pa) and np.all(p <= m.max_pa) for _, p in refs)


def test_smoother_glides_to_rest_on_tracking_loss_and_rejects_wrong_names(smoother_rig):
    s, node, pubs, refs, ex = smoother_rig
    m = s.muscles
    pubs['active'].publish(Bool(data=True))
    pubs['tracking'].publish(Bool(data=True))
    names = list(m.names)
    wrong = names[:-1] + ['no_such_muscle']
    bad_cases = [_trajectory(node, wrong, m.max_pa),
                 _trajectory(node, names[:-1], m.max_pa[:-1]),
                 _trajectory(node, names, np.full(m.n, np.nan))]
    late = _trajectory(node, names, m.max_pa)
    late.header.stamp = sec_to_stamp(now_sec(node) + 100.0)
    bad_cases.append(late)
    for msg in bad_cases:
        pubs['traj'].publish(msg)
        spin(ex, 0.3)
    print(f'\nsmoother drops: {s.drops.counts}')
    assert s.trajectories_accepted == 0
    assert s.mode == 'rest: no trajectory'
    assert np.allclose(refs[-1][1], m.rest_pa, atol=1.0)
    for key in ('unknown', 'missing', 'nonfinite', 'future'):
        assert s.drops.counts.get(f'/bip/trajectory:{key}', 0) >= 1, key
    high = np.minimum(m.rest_pa + 100000.0, m.max_pa)
    for _ in range(8):
        pubs['traj'].publish(_trajectory(node, names, high))
        spin(ex, 0.25)
    assert s.mode == 'follow'
    pubs['tracking'].publish(Bool(data=False))
    spin(ex, 2.5)
    assert s.mode == 'rest: tracking lost'
    assert np.allclose(refs[-1][1], m.rest_pa, atol=1000.0)
    assert _max_rate_ratio(s, refs) <= 1.02
    SUMMARY.add('smoother: bad /bip/trajectory', len(bad_cases), s.drops.total, 0, 0)


def test_udp_parsing_accepts_ascii_and_binary_and_rejects_garbage():
    t, p = parse_udp(b'1.5 0.1 -0.2 0.3\n')
    assert t == 1.5 and np.allclose(p, [0.1, -0.2, 0.3])
    t, p = parse_udp(struct.pack('<dddd', 2.0, 1.0, 2.0, 3.0))
    assert t == 2.0 and np.allclose(p, [1, 2, 3])
    for bad in (b'', b'1 2 3', b'nan 1 2 3', b'\xff' * 7, b'a b c d'):
        with pytest.raises(ValueError):
            parse_udp(bad)


def test_static_transform_axes_rotation_translation():
    # optical frame (x right, y down, z forward) 1 m in front of the base, looking back at it
    tf = StaticTransform([1.0, 0.0, 0.5], [0.0, 0.0, np.pi], ['z', '-x', '-y'])
    # a point 0.4 m in front of the camera, 0.1 m right, 0.2 m down
    out = tf.apply([0.1, 0.2, 0.4])
    assert np.allclose(out, [1.0 - 0.4, 0.1, 0.5 - 0.2])
    with pytest.raises(ValueError):
        StaticTransform(axes=['x', 'x', 'z'])


def test_tracker_bridge_udp_to_right_hand_at_30_hz_then_tracking_false(tmp_path, make_rig):
    tb = TrackerBridge(parameter_overrides=[
        Parameter('input', value='udp'), Parameter('udp_port', value=0),
        Parameter('translation', value=[0.5, 0.0, 0.2]), Parameter('rpy', value=[0.0, 0.0, 0.0]),
        Parameter('axes', value=['z', '-x', '-y']), Parameter('timeout_s', value=0.3)])
    rig = make_rig(tb, name='tracker_test')
    node, ex = rig.node, rig.ex
    hands, tracking = [], []
    node.create_subscription(PointStamped, '/human/right_hand',
                             lambda m: hands.append((time.monotonic(), m)), SENSOR_QOS)
    node.create_subscription(Bool, '/human/tracking',
                             lambda m: tracking.append((time.monotonic(), m.data)),
                             LATCHED_QOS)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    addr = ('127.0.0.1', tb.udp_port)
    try:
        spin(ex, 0.3)
        t0 = time.monotonic()
        k, n_bad = 0, 0
        while time.monotonic() < t0 + 2.0:       # the sensor at 60 Hz, half the packets binary
            t = time.monotonic() - t0
            if t >= k / 60.0:
                xyz = (0.1, 0.2, 0.4)             # optical: right, down, forward
                pkt = (f'{t:.6f} {xyz[0]} {xyz[1]} {xyz[2]}\n'.encode() if k % 2 else
                       struct.pack('<dddd', t, *xyz))
                sock.sendto(pkt, addr)
                if k % 20 == 0:                   # garbage and NaN now and then
                    sock.sendto(b'hello', addr)
                    sock.sendto(f'{t + 1e-4} nan 0 0'.encode(), addr)
                    n_bad += 2
                k += 1
            ex.spin_once(timeout_sec=0.002)
        t_stop = time.monotonic()
        spin(ex, 1.0)
    finally:
        sock.close()
        rig.close()
    win = [(t, m) for t, m in hands if t0 + 0.5 <= t <= t_stop - 0.1]
    rate = (len(win) - 1) / (win[-1][0] - win[0][0])
    p = win[-1][1].point
    print(f'\ntracker: {k} packets at 60 Hz -> {rate:.1f} Hz /human/right_hand; last '
          f'({p.x:.3f}, {p.y:.3f}, {p.z:.3f}) in {win[-1][1].header.frame_id}; drops '
          f'{tb.drops.counts}')
    assert 24.0 <= rate <= 36.0
    assert win[-1][1].header.frame_id == 'base_link'
    assert np.allclose([p.x, p.y, p.z], [0.5 + 0.4, -0.1, 0.2 - 0.2], atol=1e-9)
    assert any(v for _, v in tracking)
    lost = [t for t, v in tracking if not v and t > t_stop]
    assert lost and lost[0] - t_stop <= 0.3 + 2 / 30.0 + 0.15
    assert not [t for t, _ in hands if t > lost[0] + 0.05]       # no samples once lost
    assert tb.drops.counts.get('udp:format', 0) >= 1
    SUMMARY.add('tracker_bridge: bad UDP packets', n_bad, tb.drops.total, 0, 0)


def test_smoother_ticks_on_a_new_trajectory_at_most_once_per_period(smoother_rig):
    """tick_on_trajectory: a new trajectory becomes a reference at once (synchronously, not
    at the next timer tick); a burst of trajectories gives one such tick; a 30 Hz stream
    keeps the reference rate within twice rate_hz (the driver's flood guard is 30 Hz)."""
    s, node, pubs, refs, ex = smoother_rig
    m = s.muscles
    assert s.tick_on_trajectory
    pubs['active'].publish(Bool(data=True))
    pubs['tracking'].publish(Bool(data=True))
    spin(ex, 0.5)
    high = np.minimum(m.rest_pa + 50000.0, m.max_pa)
    times = np.linspace(0.0, 3.0, 10)
    traj = (now_sec(node), times, np.tile(high, (times.size, 1)))
    s._last_tick = time.monotonic() - 0.15       # well past the early-tick gap
    s._last_arrival_tick = -np.inf
    n0 = s.published
    s._take_trajectory(traj)
    assert s.published == n0 + 1 and s.mode == 'follow'
    for _ in range(5):                           # a burst: no further tick at once
        s._take_trajectory(traj)
    assert s.published == n0 + 1 and s._pending
    steps = _record_limiter(s)
    n1, t0 = len(refs), time.monotonic()
    while time.monotonic() - t0 < 2.0:
        pubs['traj'].publish(_trajectory(node, m.names, high))
        spin(ex, 1.0 / 30.0)
    spin(ex, 0.2)
    rate = (len(refs) - n1) / (time.monotonic() - t0)
    print(f'\nreference rate under a 30 Hz trajectory stream: {rate:.1f} Hz')
    assert rate <= 2.0 * s.rate_hz + 1.0
    # The rate limit in the limiter's own dt (early ticks are 20-80 ms apart, so the 2 % that
    # _max_rate_ratio allows between the header stamps and the limiter's monotonic dt is a
    # few ms there, less than one descheduling of the test under CPU steal).
    assert len(steps) > 10 and max(steps) <= 1.0 + 1e-9
