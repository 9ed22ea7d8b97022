"""Fault injection on the other subscribed topics, in-process: sim_plant /pam/valve_command,
sim_partner /pam/state, tracker_bridge point / pose / markers inputs, and the recorder (which
records raw bytes) fed garbage. Each bad-input class is dropped and counted in /diagnostics,
nothing escapes a callback, and the node still works afterwards. Counts print with -s."""
from __future__ import annotations

import math
import time

import numpy as np
import pytest

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped
from node_harness import FaultSummary, NodeRig
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from bip_ros.ros.convert import joint_state, now_sec, sec_to_stamp
from bip_ros.ros.qos import COMMAND_QOS, RELIABLE_QOS, SENSOR_QOS

SUMMARY = FaultSummary()


@pytest.fixture(scope='module', autouse=True)
def ros(ros_context):
    yield
    SUMMARY.print_table('sim_plant, sim_partner, tracker_bridge, recorder')


class Harness(NodeRig):
    """One node under test plus a test node on one executor; exceptions out of callbacks
    (spun or called directly) are counted as crashes instead of failing at once."""

    def __init__(self, node):
        super().__init__(node, name=f'{node.get_name()}_faults_test', count_crashes=True,
                         step=0.003)
        self.dut = node
        self.injected = 0
        self.diag = []
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diag.append,
                                      RELIABLE_QOS)

    def call(self, fn, msg):
        try:
            fn(msg)
        except Exception:  # noqa: BLE001
            self.crashes += 1

    def now(self):
        return now_sec(self.node)

    def inject(self, pub, cases):
        """Publish every message of ``cases`` ({reason: [msg, ...]}) and spin a little."""
        for msgs in cases.values():
            for msg in msgs:
                pub.publish(msg)
                self.injected += 1
                self.spin(0.01)
        self.spin(0.1)

    def flood(self, callback, make_msg, rate_hz, seconds=0.5, burst=20):
        """``make_msg()`` straight into ``callback`` at about ``rate_hz`` for ``seconds``."""
        t0, n = time.monotonic(), 0
        while time.monotonic() < t0 + seconds:
            for _ in range(burst):
                self.call(callback, make_msg())
                n += 1
            self.spin(burst / rate_hz)
        self.injected += n
        return n, time.monotonic() - t0

    def diagnostics(self, publish, status_prefix):
        """Publish the node's /diagnostics now and return the values of its status."""
        n = len(self.diag)
        publish()
        self.spin(1.0, until=lambda: any(st.name.startswith(status_prefix)
                                         for a in self.diag[n:] for st in a.status))
        for arr in reversed(self.diag):
            for st in arr.status:
                if st.name.startswith(status_prefix):
                    return {kv.key: kv.value for kv in st.values}
        return {}


def _assert_counted(counts, values, topic, reasons):
    """Every reason counted (node and /diagnostics ``inputs``), and every message received on
    ``topic`` accounted for: accepted or dropped with a reason."""
    for reason in reasons:
        k = f'{topic}:{reason}'
        assert counts.get(k, 0) >= 1, (k, counts)
        assert int(values.get(f'drops {k}', 0)) >= 1, (k, values)
    dropped = sum(int(v) for k, v in values.items() if k.startswith(f'drops {topic}:'))
    assert int(values[f'received {topic}']) == int(values[f'accepted {topic}']) + dropped, values


def _joint_cases(h, names, good, lo, hi):
    """Bad JointStates of every class (names, lengths, NaN/inf, range, stamps)."""
    now = h.now()

    def js(values, nm=None, stamp=None):
        return joint_state(names if nm is None else nm, values,
                                  sec_to_stamp(now if stamp is None else stamp))
    nan, inf, high, low = good.copy(), good.copy(), good.copy(), good.copy()
    nan[3], inf[5], high[0], low[1] = math.nan, -math.inf, hi + 1.0, lo - 1.0
    return {
        'nonfinite': [js(nan), js(inf)],
        'range': [js(high), js(low), js(good * 1e9)],
        'length': [js(good[:-1]), js(np.zeros(0))],
        'unknown': [js(good, names[:-1] + ['elbow_motor'])],
        'duplicate': [js(good, names[:-1] + [names[0]])],
        'missing': [js(good[:-1], names[:-1])],
    }, js


# ---------------------------------------------------------------------- sim_plant
def test_sim_plant_drops_bad_valve_commands_and_still_follows_good_ones():
    from bip_ros.ros.nodes.sim_plant import SimPlant
    h = Harness(SimPlant(parameter_overrides=[Parameter('diagnostics_period_s', value=60.0)]))
    sensor = []
    h.node.create_subscription(JointState, '/pam/sensor',
                               lambda m: sensor.append(np.array(m.position)), SENSOR_QOS)
    pub = h.node.create_publisher(JointState, '/pam/valve_command', COMMAND_QOS)
    try:
        sp, m = h.dut, h.dut.muscles
        names, rest = list(m.names), m.rest_pa
        supply = sp.params_.supply_pressure_pa
        h.spin(0.3, until=lambda: len(sensor) > 10)
        cases, js = _joint_cases(h, names, rest, 0.0, supply)
        now = h.now()
        cases['future'] = [js(rest, stamp=now + 5.0)]
        cases['stale'] = [js(rest, stamp=now - 5.0)]
        h.inject(pub, cases)
        t1 = h.now()
        for stamp in (t1, t1 - 0.01):                       # accepted, then out of order
            pub.publish(js(rest, stamp=stamp))
            h.spin(0.02)
        h.injected += 1
        cases['out_of_order'] = [None]
        assert sp.commands_received <= 1
        # flood at 10x the driver's 500 Hz
        guard0 = sp.command_input.guard.allowed
        n, el = h.flood(sp.command_input, lambda: js(rest, stamp=h.now()), 5000.0)
        passed = sp.command_input.guard.allowed - guard0
        cases['flood'] = [None]
        # still working: a good step is followed
        target = np.minimum(rest + 100000.0, m.max_pa)
        t0 = time.monotonic()
        while time.monotonic() < t0 + 1.5:
            pub.publish(js(target, stamp=h.now()))
            h.spin(0.004)
        values = h.diagnostics(sp.diagnostics.publish, 'sim_plant: inputs')
        counts = sp.drops.counts
        err = float(np.max(np.abs(np.median(sensor[-20:], axis=0) - target)))
        print(f'\nsim_plant drops {counts}; flood {n} in {el:.2f} s, {passed} passed; step '
              f'error after 1.5 s {err:.0f} Pa')
        _assert_counted(counts, values, '/pam/valve_command', cases)
        assert passed <= 1500.0 * el + 50 + 1
        assert err < 15000.0
        viol = sum(int(not np.all(np.isfinite(s))) for s in sensor)
        assert sp.loop.running and sp.loop.stats.errors == 0
        SUMMARY.add('sim_plant: bad /pam/valve_command + flood', h.injected, sp.drops.total,
                    h.crashes + int(not sp.loop.running), viol)
        assert h.crashes == 0 and viol == 0
    finally:
        h.close()


# ---------------------------------------------------------------------- sim_partner
def test_sim_partner_drops_bad_pam_state_and_keeps_publishing_the_hand():
    from bip_ros.ros.nodes.sim_partner import SimPartner
    h = Harness(SimPartner(parameter_overrides=[Parameter('mode', value='follow')]))
    hands = []
    h.node.create_subscription(PointStamped, '/human/right_hand',
                               lambda m: hands.append((time.monotonic(), np.array(
                                   [m.point.x, m.point.y, m.point.z]))), SENSOR_QOS)
    pub = h.node.create_publisher(JointState, '/pam/state', SENSOR_QOS)
    try:
        sp, m = h.dut, h.dut.muscles
        names, rest = list(m.names), m.rest_pa
        h.spin(0.5, until=lambda: len(hands) > 3)
        hand0 = sp.robot_hand.copy()
        cases, js = _joint_cases(h, names, rest, m.min_pa[0] - 50000.0, m.max_pa[0] + 50000.0)
        h.inject(pub, cases)
        assert np.array_equal(sp.robot_hand, hand0), 'a bad /pam/state moved the robot hand'
        n, el = h.flood(sp.state_input, lambda: js(rest), 20000.0)   # 200x the 100 Hz
        cases['flood'] = [None]
        # still working: a good state moves the robot hand; the partner keeps publishing
        up = np.minimum(rest + 150000.0, m.max_pa)
        accepted0 = sp.states_accepted
        for _ in range(10):
            pub.publish(js(up, stamp=h.now()))
            h.spin(0.01)
        t_pub = time.monotonic()
        h.spin(0.5)
        values = h.diagnostics(sp.diag.publish, 'sim_partner: inputs')
        counts = sp.drops.counts
        moved = float(np.linalg.norm(sp.robot_hand - hand0))
        recent = [p for t, p in hands if t > t_pub]
        print(f'\nsim_partner drops {counts}; flood {n} in {el:.2f} s; robot hand moved '
              f'{moved:.3f} m on a good state; {len(recent)} hand samples in 0.5 s')
        _assert_counted(counts, values, '/pam/state', cases)
        assert sp.states_accepted > accepted0 and moved > 1e-3
        assert len(recent) >= 8
        viol = sum(int(not np.all(np.isfinite(p))) for _, p in hands)
        SUMMARY.add('sim_partner: bad /pam/state + flood', h.injected, sp.drops.total,
                    h.crashes, viol)
        assert h.crashes == 0 and viol == 0
    finally:
        h.close()


# ---------------------------------------------------------------------- tracker_bridge
@pytest.mark.parametrize('kind', ['point', 'pose', 'markers'])
def test_tracker_bridge_drops_bad_inputs_and_recovers(kind):
    from bip_ros.ros.nodes.tracker_bridge import DEFAULT_TOPICS, TrackerBridge
    tb_node = TrackerBridge(parameter_overrides=[
        Parameter('input', value=kind), Parameter('input_frame_id', value='camera'),
        Parameter('timeout_s', value=0.3), Parameter('diagnostics_period_s', value=60.0)])
    h = Harness(tb_node)
    hands = []
    h.node.create_subscription(PointStamped, '/human/right_hand',
                               lambda m: hands.append((time.monotonic(), np.array(
                                   [m.point.x, m.point.y, m.point.z]))), SENSOR_QOS)
    msg_type = {'point': PointStamped, 'pose': PoseStamped, 'markers': MarkerArray}[kind]
    pub = h.node.create_publisher(msg_type, DEFAULT_TOPICS[kind], SENSOR_QOS)
    tb = h.dut
    callback = tb.sample_input
    good = (0.4, -0.1, 0.2)

    def make(xyz=good, stamp=None, frame='camera', joint=tb.joint_index, body=0):
        st = sec_to_stamp(h.now() if stamp is None else stamp)
        if kind == 'point':
            msg = PointStamped()
            msg.header.stamp, msg.header.frame_id = st, frame
            msg.point.x, msg.point.y, msg.point.z = (float(v) for v in xyz)
            return msg
        if kind == 'pose':
            msg = PoseStamped()
            msg.header.stamp, msg.header.frame_id = st, frame
            q = msg.pose.position
            q.x, q.y, q.z = (float(v) for v in xyz)
            return msg
        mk = Marker()
        mk.header.stamp, mk.header.frame_id = st, frame
        mk.id = body * 100 + joint
        q = mk.pose.position
        q.x, q.y, q.z = (float(v) for v in xyz)
        return MarkerArray(markers=[mk])

    def stream(seconds):
        t0 = time.monotonic()
        while time.monotonic() < t0 + seconds:
            pub.publish(make())
            h.spin(1 / 60.0)
    try:
        stream(0.5)
        assert tb.tracking and tb.samples_in > 5
        now = h.now()
        cases = {'nonfinite': [make((math.nan, 0, 0)), make((0, math.inf, 0))],
                 'range': [make((100.0, 0, 0)), make((1e300, 0, 0))],
                 'frame': [make(frame='kinect_rgb')],
                 'future': [make(stamp=now + 5.0)],
                 'stale': [make(stamp=now - 5.0)]}
        if kind == 'markers':
            cases['no_body'] = [make(joint=3), MarkerArray()]
        h.inject(pub, cases)
        t1 = h.now()
        for stamp in (t1, t1 - 0.01):                       # accepted, then out of order
            h.call(callback, make(stamp=stamp))
        h.injected += 1
        cases['out_of_order'] = [None]
        n, el = h.flood(callback, make, 1200.0)             # 10x the 120 Hz flood guard
        cases['flood'] = [None]
        t_good = time.monotonic()
        stream(0.5)
        values = h.diagnostics(tb.diagnostics.publish, 'tracker_bridge: inputs')
        counts = tb.drops.counts
        recent = [p for t, p in hands if t > t_good + 0.1]
        print(f'\ntracker_bridge {kind} drops {counts}; flood {n} in {el:.2f} s; '
              f'{len(recent)} hands after')
        _assert_counted(counts, values, '/' + DEFAULT_TOPICS[kind], cases)   # resolved name
        assert tb.tracking and len(recent) >= 5
        assert np.allclose(recent[-1], good, atol=1e-9)
        viol = sum(int(not np.all(np.isfinite(p)) or np.linalg.norm(p) > tb.max_distance_m)
                   for _, p in hands)
        SUMMARY.add(f'tracker_bridge {kind}: bad input + flood', h.injected, tb.drops.total,
                    h.crashes, viol)
        assert h.crashes == 0 and viol == 0
    finally:
        h.close()


# ---------------------------------------------------------------------- recorder
def test_recorder_survives_garbage_and_writes_a_readable_bag(tmp_path):
    from bip_ros.io.bags import BagError, read_streams
    from bip_ros.ros.nodes.recorder import Recorder
    h = Harness(Recorder(parameter_overrides=[Parameter('out_dir', value=str(tmp_path))]))
    pubs = {'/pam/state': h.node.create_publisher(JointState, '/pam/state', SENSOR_QOS),
            '/pam/reference': h.node.create_publisher(JointState, '/pam/reference',
                                                      RELIABLE_QOS),
            '/human/right_hand': h.node.create_publisher(PointStamped, '/human/right_hand',
                                                         SENSOR_QOS)}
    rec = h.dut
    try:
        h.spin(0.5)
        res = rec._srv_start(Trigger.Request(), Trigger.Response())
        assert res.success, res.message
        h.spin(0.2)
        names = [f'm{i}' for i in range(27)]
        n = 0
        garbage = [joint_state(names, np.full(27, math.nan), sec_to_stamp(0.0)),
                   JointState(),
                   joint_state(['x'] * 5, np.zeros(10000), sec_to_stamp(1e9)),
                   joint_state(names, np.full(27, math.inf), sec_to_stamp(h.now() + 1e6))]
        for k in range(200):
            for topic in ('/pam/state', '/pam/reference'):
                pubs[topic].publish(garbage[k % len(garbage)])
                n += 1
            hand = PointStamped()
            hand.point.x = math.nan if k % 2 else 1e308
            pubs['/human/right_hand'].publish(hand)
            n += 1
            h.spin(0.002)
        h.spin(0.5)
        res = rec._srv_stop(Trigger.Request(), Trigger.Response())
        assert res.success, res.message
        h.injected += n
        bag = tmp_path / 'demo_001'
        # readable: rosbags opens it as it is (no recovery) and every recorded message is there
        from rosbags.rosbag2 import Reader
        with Reader(bag) as reader:
            counts = {c.topic: c.msgcount for c in reader.connections}
            n_read = sum(1 for _ in reader.messages())
        print(f'\nrecorder: {n} garbage messages published, {rec.messages} recorded; read back '
              f'{counts}')
        assert rec.messages >= n // 2                 # best effort: DDS may drop some
        assert set(counts) == {'/pam/state', '/pam/reference', '/human/right_hand'}
        assert n_read == sum(counts.values()) == rec.messages
        # the hand stream decodes whole (NaN and 1e308 are values, not damage)
        hand = read_streams(bag, ['/human/right_hand'])['/human/right_hand']
        assert len(hand.t) == counts['/human/right_hand']
        # the JointState garbage mixes name sets: one clear error naming the topic, no crash
        with pytest.raises(BagError, match='/pam/state'):
            read_streams(bag, ['/pam/state', '/pam/reference'])
        SUMMARY.add('recorder: garbage on recorded topics', n, 0, h.crashes, 0)
        assert h.crashes == 0
    finally:
        h.close()
