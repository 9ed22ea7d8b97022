"""The nodes as ordinary ROS 2 citizens (in-process): default-QoS tools match every topic,
relative names follow the namespace (two rigs on one domain do not interfere), every writable
parameter changes behaviour at run time, and the launch file's parameters win over the
shipped files in any namespace."""
from __future__ import annotations

import math
import time
from pathlib import Path

import pytest
from geometry_msgs.msg import PointStamped
from node_harness import spin
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from trajectory_msgs.msg import JointTrajectory

from bip_ros.ros.convert import now_sec, phase_values, sec_to_stamp

DEFAULT = QoSProfile(depth=10)      # what ros2 topic pub / echo and a plain node use


@pytest.fixture(scope='module', autouse=True)
def ros(ros_context):
    yield


def _params(**kw):
    return [Parameter(k, value=v) for k, v in kw.items()]


@pytest.fixture(scope='module')
def graph(ros_context):
    """One of every node in the default namespace (pam_driver on its internal backend, with
    /pam/valve_command; a second pam_driver on the sim backend only for /pam/sensor is not
    needed: that subscription is best effort and volatile, which any publisher matches)."""
    from node_harness import NodeRig

    from bip_ros.ros.nodes.bip_node import BipNode
    from bip_ros.ros.nodes.pam_driver import PamDriver
    from bip_ros.ros.nodes.recorder import Recorder
    from bip_ros.ros.nodes.sim_partner import SimPartner
    from bip_ros.ros.nodes.sim_plant import SimPlant
    from bip_ros.ros.nodes.smoother import Smoother
    from bip_ros.ros.nodes.tracker_bridge import TrackerBridge
    rig = NodeRig(BipNode(), Smoother(), SimPlant(), SimPartner(),
                  PamDriver(parameter_overrides=_params(backend='internal',
                                                        publish_valve_command=True)),
                  TrackerBridge(parameter_overrides=_params(input='point')),
                  Recorder(parameter_overrides=_params(topics=['human/right_hand',
                                                               'human/tracking', 'bip/active'])),
                  name='citizen_test')
    yield rig
    rig.close()


INPUTS = [(PointStamped, 'human/right_hand'), (Bool, 'human/tracking'), (Bool, 'bip/active'),
          (JointTrajectory, 'bip/trajectory'), (JointState, 'pam/reference'),
          (JointState, 'pam/valve_command'), (JointState, 'pam/state'),
          (PointStamped, 'tracker/point')]
OUTPUTS = [(PointStamped, 'human/right_hand'), (Bool, 'human/tracking'), (Bool, 'bip/active'),
           (JointState, 'bip/phase'), (JointTrajectory, 'bip/trajectory'),
           (JointState, 'pam/reference'), (JointState, 'pam/state'),
           (JointState, 'pam/sensor'), (JointState, 'pam/valve_command')]


@pytest.mark.parametrize('msg_type,topic', INPUTS, ids=[t for _, t in INPUTS])
def test_a_default_qos_publisher_is_accepted_on_every_input(graph, msg_type, topic):
    """``ros2 topic pub`` / a third-party node with default QoS (reliable, volatile) matches
    every subscription of ours (no durability or reliability refusal)."""
    pub = graph.node.create_publisher(msg_type, topic, DEFAULT)
    try:
        n_subs = len(graph.node.get_subscriptions_info_by_topic(topic))
        assert spin(graph.ex, 10.0, until=lambda: n_subs > 0 and
                    pub.get_subscription_count() >= n_subs), \
            f'{topic}: {pub.get_subscription_count()} of {n_subs} subscriptions matched'
    finally:
        graph.node.destroy_publisher(pub)


@pytest.mark.parametrize('msg_type,topic', OUTPUTS, ids=[t for _, t in OUTPUTS])
def test_a_default_qos_subscriber_receives_every_output(graph, msg_type, topic):
    """``ros2 topic echo`` with default QoS (reliable) matches every publisher of ours."""
    sub = graph.node.create_subscription(msg_type, topic, lambda m: None, DEFAULT)
    try:
        n_pubs = len(graph.node.get_publishers_info_by_topic(topic))
        assert spin(graph.ex, 10.0, until=lambda: n_pubs > 0 and
                    sub.get_publisher_count() >= n_pubs), \
            f'{topic}: {sub.get_publisher_count()} of {n_pubs} publishers matched'
    finally:
        graph.node.destroy_subscription(sub)


def test_bip_phase_is_a_joint_state_named_by_its_fields(graph):
    """``bip/phase``: sensor_msgs/JointState, joints ``phase`` (position = phase, velocity =
    phase velocity) and ``phase_std`` (their standard deviations), stamped."""
    got = []
    sub = graph.node.create_subscription(JointState, 'bip/phase', got.append, DEFAULT)
    bip = graph.nodes[0]
    try:
        spin(graph.ex, 2.0, until=lambda: sub.get_publisher_count() > 0)
        bip._publish_phase()
        assert spin(graph.ex, 5.0, until=lambda: got)
    finally:
        graph.node.destroy_subscription(sub)
    m = got[-1]
    assert list(m.name) == ['phase', 'phase_std']
    assert len(m.position) == 2 and len(m.velocity) == 2 and len(m.effort) == 0
    f = bip.filter
    assert phase_values(m) == pytest.approx((f.phase, f.phase_velocity, f.phase_std,
                                             f.phase_velocity_std))
    assert m.header.stamp.sec > 0


# ---------------------------------------------------------------------- namespaces
def test_two_namespaced_rigs_on_one_domain_do_not_interfere(make_rig):
    """Two simulated partners and filters, in /arm1 and /arm2: each filter hears only its own
    partner; nothing is published on the global names."""
    from bip_ros.ros.nodes.bip_node import BipNode
    from bip_ros.ros.nodes.sim_partner import SimPartner
    parts = {ns: SimPartner(namespace=ns, parameter_overrides=_params(frame_id=f'f_{ns}'))
             for ns in ('arm1', 'arm2')}
    bips = {ns: BipNode(namespace=ns, parameter_overrides=_params(frame_id=f'f_{ns}'))
            for ns in ('arm1', 'arm2')}
    rig = make_rig(*parts.values(), *bips.values(), name='ns_test')
    frames = {ns: set() for ns in ('arm1', 'arm2', 'global')}
    for ns in ('arm1', 'arm2'):
        rig.node.create_subscription(PointStamped, f'/{ns}/human/right_hand',
                                     lambda m, ns=ns: frames[ns].add(m.header.frame_id), DEFAULT)
    rig.node.create_subscription(PointStamped, '/human/right_hand',
                                 lambda m: frames['global'].add(m.header.frame_id), DEFAULT)
    assert rig.spin(15.0, until=lambda: all(bips[ns].accepted >= 10 for ns in bips))
    assert frames == {'arm1': {'f_arm1'}, 'arm2': {'f_arm2'}, 'global': set()}
    for ns, bip in bips.items():
        # a wrong frame would be dropped: every sample each filter got was its own partner's
        assert bip.drops.total == 0, bip.drops.counts
        assert bip.inputs.accepted(f'/{ns}/human/right_hand') == bip.accepted
        topics = {name for name, _ in rig.node.get_publisher_names_and_types_by_node(
            'bip_node', f'/{ns}')}
        assert {f'/{ns}/bip/phase', f'/{ns}/bip/trajectory', f'/{ns}/bip/active',
                '/diagnostics'} <= topics, topics
    services = {name for name, _ in rig.node.get_service_names_and_types_by_node(
        'bip_node', '/arm1')}
    assert '/arm1/bip_node/reset' in services


# ---------------------------------------------------------------------- run-time parameters
def _set(node, **values):
    res = node.set_parameters(_params(**values))
    assert all(r.successful for r in res), [r.reason for r in res]


def test_no_parameter_is_accepted_and_then_ignored():
    """Every writable parameter of every node is applied at run time (dynamic) or read-only."""
    from bip_ros.params import NODES
    lazy = {n: [p.name for p in spec if not (p.read_only or p.dynamic)]
            for n, spec in NODES.items()}
    assert not any(lazy.values()), lazy


def test_sim_partner_parameters_apply_at_the_next_repetition(make_rig):
    from std_srvs.srv import Trigger
    from node_harness import call

    from bip_ros.ros.nodes.sim_partner import SimPartner
    sp = SimPartner()
    rig = make_rig(sp, name='partner_params_test')
    assert sp.partner.speed == 'normal'
    first = sp.partner
    _set(sp, speed='fast', participant_index=3, seed=5, pause_s=1.5, start_delay_s=7.0,
         goal_xyz=[0.4, -0.2, -0.1], dropout_probability=0.25, robot_seed=4)
    assert sp.partner is first                        # the running repetition goes on
    cli = rig.node.create_client(Trigger, '/sim_partner/restart')
    assert call(rig.ex, cli, Trigger.Request()).success
    p = sp.partner
    assert (p.speed, p.params.participant, p.pause_s) == ('fast', 'P04', 1.5)
    assert p.params.dropout_probability == 0.25
    assert list(p.goal) == pytest.approx([0.4, -0.2, -0.1])
    assert sp.t0 - now_sec(sp) == pytest.approx(7.0, abs=1.0)
    frames = []
    rig.node.create_subscription(PointStamped, 'human/right_hand',
                                 lambda m: frames.append(m.header.frame_id), DEFAULT)
    _set(sp, frame_id='elsewhere', rate_hz=60.0)      # at once
    frames.clear()
    assert rig.spin(5.0, until=lambda: len(frames) >= 5)
    assert set(frames[-3:]) == {'elsewhere'}
    _set(sp, tracking_loss_at_s=0.0)
    assert rig.spin(3.0, until=lambda: not sp.tracked)


def test_sim_partner_waits_for_bip_node_and_offers_the_hand_again(make_rig):
    """``wait_for_bip``: the hand stays at rest until bip_node is active, then the go delay
    runs; ``repeat_after_s``: an ended interaction (bip/active true -> false) brings the next
    repetition, so no interaction hangs on start-up timing."""
    from bip_ros.ros.nodes.sim_partner import SimPartner
    from bip_ros.ros.qos import LATCHED_QOS
    sp = SimPartner(namespace='waiting', parameter_overrides=_params(
        wait_for_bip=True, repeat_after_s=0.3, start_delay_s=0.0))   # no bip_node in /waiting
    rig = make_rig(sp, name='partner_wait_test')
    hands = []
    rig.node.create_subscription(PointStamped, '/waiting/human/right_hand',
                                 lambda m: hands.append((m.point.x, m.point.y, m.point.z)),
                                 DEFAULT)
    rig.spin(2.5)
    assert len(hands) > 30 and len(set(hands[-20:])) <= 20
    rest = sp.partner.sample(0.0, sp.robot_hand)
    assert sp._held() and sp.t0 <= now_sec(sp)        # would have gone: it is held
    active = rig.node.create_publisher(Bool, '/waiting/bip/active', LATCHED_QOS)
    active.publish(Bool(data=False))                  # bip_node active, idle
    assert rig.spin(5.0, until=lambda: not sp._held())
    assert rig.spin(8.0, until=lambda: sp.partner.onset_time is not None and
                    math.dist(hands[-1], rest) > 0.1), 'the reach did not start'
    active.publish(Bool(data=True))
    active.publish(Bool(data=False))                  # the interaction ended
    assert rig.spin(5.0, until=lambda: sp.repetition == 1)


def _hand(node, xyz, age_s=0.0):
    msg = PointStamped()
    msg.header.stamp = sec_to_stamp(now_sec(node) - age_s)
    msg.header.frame_id = 'base_link'
    msg.point.x, msg.point.y, msg.point.z = xyz
    return msg


def test_bip_node_input_checks_and_filter_noise_apply_at_once(make_rig):
    from bip_ros.ros.nodes.bip_node import BipNode
    bip = BipNode()
    make_rig(bip, name='bip_params_test')
    rest = (0.5, -0.3, -0.3)
    assert bip.hand_input(_hand(bip, rest, age_s=0.3))          # within max_age_s 0.5
    _set(bip, max_age_s=0.1)
    assert not bip.hand_input(_hand(bip, rest, age_s=0.3))
    assert 'human/right_hand:stale' in ''.join(bip.drops.counts) or bip.drops.total == 1
    _set(bip, max_future_s=0.0)
    assert not bip.hand_input(_hand(bip, rest, age_s=-0.05))
    _set(bip, workspace_max_xyz=[0.4, 1.5, 1.5])
    assert not bip.hand_input(_hand(bip, rest))
    _set(bip, workspace_max_xyz=[2.5, 1.5, 1.5], workspace_min_xyz=[0.6, -1.5, -1.5])
    assert not bip.hand_input(_hand(bip, rest))
    _set(bip, workspace_min_xyz=[-1.5, -1.5, -1.5])
    assert bip.hand_input(_hand(bip, rest))
    _set(bip, max_rate_hz=1.0)
    assert bip.hand_input.guard.max_rate_hz == 1.0
    _set(bip, phase_accel_noise=0.5, measurement_noise_scale=4.0)
    assert bip.filter.phase_accel_noise == 0.5
    assert bip.filter.config.measurement_noise_scale == 4.0


def test_replayer_parameters_apply_at_once(make_rig):
    from bip_ros.ros.nodes.replayer import Replayer
    rp = Replayer(parameter_overrides=_params(start_delay_s=0.0, autoplay=False))
    rig = make_rig(rp, name='replayer_params_test')
    got = []
    rig.node.create_subscription(PointStamped, 'human/right_hand', got.append, DEFAULT)
    tracking = []
    rig.node.create_subscription(Bool, 'human/tracking', tracking.append, DEFAULT)
    _set(rp, frame_id='bag_frame', restamp=False, publish_tracking=False, loop=True,
         clock_rate_hz=50.0)
    rp.go.set()
    assert rig.spin(10.0, until=lambda: len(got) >= 5)
    assert {m.header.frame_id for m in got} == {'bag_frame'}
    assert got[0].header.stamp.sec < 1000                       # bag time, not restamped
    assert tracking == []
    assert rp.done.is_set() is False


# ---------------------------------------------------------------------- launch parameters
def test_launch_parameters_win_over_the_shipped_files_in_any_namespace(tmp_path, ros_context):
    """What handshake.launch.py hands a node (``launch_params.node_params_file``): read by rcl
    for a namespaced ``replayer``, the launch argument wins over ``config/replayer.yaml``."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    from bip_ros import paths
    from bip_ros.ros.launch_params import node_params_file
    f = node_params_file(paths.share_dir() / 'config', 'replayer',
                         overrides={'bag': '/some/bag', 'rate': 2.0, 'use_sim_time': True},
                         out_dir=tmp_path)
    ctx = Context()
    rclpy.init(context=ctx, args=['--ros-args', '--params-file', str(f)])
    try:
        node = Node('replayer', namespace='arm1', context=ctx,
                    automatically_declare_parameters_from_overrides=True)
        values = {p.name: p.value for p in node._parameters.values()}
        assert values['bag'] == '/some/bag' and values['rate'] == 2.0
        assert values['use_sim_time'] is True
        assert values['frame_id'] == 'base_link'               # the shipped file still applies
        assert len(values['muscle_names']) == 27               # and the muscle set
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    time.sleep(0)


# ---------------------------------------------------------------------- no hang at one phase
def test_an_interaction_stuck_at_one_phase_ends_and_the_next_starts(make_rig):
    """The hang seen under ros2 launch (started by a hand that moved, then no progress): the
    stall / maximum-duration rules end it, and the next movement starts interaction 2."""
    from bip_ros.ros.nodes.bip_node import BipNode
    bip = BipNode(parameter_overrides=_params(stall_timeout_s=0.8, stall_min_progress=0.5,
                                              max_duration_s=3.0))
    rig = make_rig(bip, name='stall_test')

    def hold(xyz, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            bip.hand_input(_hand(bip, xyz))
            rig.spin(1.0 / 30.0)

    rest, moved = (0.5, -0.3, -0.3), (0.56, -0.3, -0.3)
    hold(rest, 0.5)
    hold(moved, 0.3)
    assert bip.interactions == 1 and bip.active
    end = time.monotonic() + 10.0
    while bip.active and time.monotonic() < end:      # the hand stays there, tracked
        hold(moved, 0.1)
    assert not bip.active
    assert bip.interaction.last_event.reason.value in ('stalled', 'max_duration')
    hold(moved, 0.3)                                  # idle: the hand is still there
    hold(rest, 0.5)                                   # the hand moves again: the next one
    assert bip.interactions == 2 and bip.active


def test_handshake_launch_file_hands_its_arguments_to_the_nodes(tmp_path):
    """handshake.launch.py (evaluated with launch, when installed): ``replay:=BAG rate:=2.0
    use_sim_time:=true namespace:=arm1`` reach the replayer / every node in its params file."""
    pytest.importorskip('launch_ros', reason='launch / launch_ros not installed '
                                             '(../shared/tools/ros2_jazzy_tools)')
    import importlib.util

    import yaml
    from launch import LaunchContext

    from bip_ros import paths
    spec = importlib.util.spec_from_file_location(
        'handshake_launch', paths.share_dir() / 'launch_scripts' / 'handshake.launch.py')
    if spec is None or not (paths.share_dir() / 'launch_scripts').is_dir():
        pytest.skip('not a source checkout')
    mod = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(mod)
    except ImportError as exc:
        pytest.skip(f'launch file imports: {exc}')
    ctx = LaunchContext()
    ctx.launch_configurations.update({'replay': '/data/my_bag', 'rate': '2.0',
                                      'use_sim_time': 'true', 'namespace': 'arm1'})
    import ament_index_python.packages as aip
    real = aip.get_package_share_directory
    aip.get_package_share_directory = lambda name: str(paths.share_dir())
    mod.get_package_share_directory = aip.get_package_share_directory
    try:
        nodes = {n.node_executable: n for n in mod._nodes(ctx)}
    finally:
        aip.get_package_share_directory = real
    assert 'sim_partner' not in nodes and 'replayer' in nodes

    def params(n):
        (f,) = n._Node__parameters                  # one launch_ros ParameterFile
        path = f.evaluate(ctx) if hasattr(f, 'evaluate') else f
        return yaml.safe_load(Path(str(path)).read_text())['/**']['ros__parameters']
    rp, bip = params(nodes['replayer']), params(nodes['bip_node'])
    assert rp['bag'] == '/data/my_bag' and rp['rate'] == 2.0 and 'use_sim_time' not in rp
    assert bip['use_sim_time'] is True and bip['autostart'] is True
    assert all(n._Node__node_namespace == 'arm1' for n in nodes.values())
