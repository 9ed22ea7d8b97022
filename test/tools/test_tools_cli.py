"""The ros2 CLI against running bip_ros nodes (colcon workspace): ``ros2 topic pub --once`` and
``ros2 topic echo --once`` with default QoS (reliable, volatile, keep last 10: what a
third-party node or a user's tool uses), ``ros2 param set`` (applied or refused with a reason;
the per-parameter behaviour test is the nodes' own), ``ros2 lifecycle set`` through the full
cycle of every lifecycle node."""
from __future__ import annotations

import time

import pytest
import tools_env as te
import yaml
from conftest import Graph

DEFAULT_QOS = ['--qos-reliability', 'reliable', '--qos-durability', 'volatile']


def _muscle_state() -> str:
    from bip_ros.paths import config_path

    p = yaml.safe_load(config_path('muscles').read_text())['/**']['ros__parameters']
    return (f'{{name: {p["muscle_names"]}, position: {p["rest_pressure_pa"]}}}')


@pytest.fixture(scope='module')
def inputs_graph(colcon_ws, tmp_path_factory):
    """The nodes a third-party publisher talks to, each started by ``ros2 run``."""
    env = colcon_ws.env(te.fresh_domain())
    graph = Graph(tmp_path_factory.mktemp('inputs_graph'), env)
    graph.run_node('bip_node')
    graph.run_node('smoother')
    graph.run_node('pam_driver', '-p', 'backend:=internal')
    for kind in ('point', 'pose', 'markers'):
        graph.run_node('tracker_bridge', '-r', f'__node:=tb_{kind}', '-p', f'input:={kind}',
                       name=f'tb_{kind}')
    graph.run_node('recorder', '-p', f'out_dir:={graph.tmp / "rec"}')
    graph.run_node('replayer', '-p', 'autoplay:=false')
    # a second pam/reference publisher would latch the driver's e-stop: its own topic here
    graph.run_node('trajectory_player', '-r', 'pam/reference:=player/reference')
    names = ['bip_node', 'smoother', 'pam_driver', 'tb_point', 'tb_pose', 'tb_markers',
             'recorder', 'replayer', 'trajectory_player']
    seen = te.probe(['nodes', *names, '--timeout', '120'], env, timeout=120)
    assert seen['ok'], seen
    yield graph
    graph.close()


@pytest.fixture(scope='module')
def handshake_graph(colcon_ws, tmp_path_factory):
    """``ros2 launch bip_ros handshake.launch.py`` running."""
    env = colcon_ws.env(te.fresh_domain())
    graph = Graph(tmp_path_factory.mktemp('handshake_graph'), env)
    graph.start('launch', [str(te.BIN / 'ros2'), 'launch', 'bip_ros', 'handshake.launch.py'])
    seen = te.probe(['nodes', 'sim_plant', 'pam_driver', 'smoother', 'bip_node', 'sim_partner',
                     '--timeout', '120'], env, timeout=120)
    assert seen['ok'], seen
    yield graph
    graph.close()


# topic, type, message, matching subscriptions expected (default QoS)
PUB = [
    ('/human/right_hand', 'geometry_msgs/msg/PointStamped',
     '{header: {frame_id: base_link}, point: {x: 0.8, y: -0.2, z: -0.3}}', 1),
    ('/human/tracking', 'std_msgs/msg/Bool', '{data: true}', 2),
    ('/pam/reference', 'sensor_msgs/msg/JointState', None, 1),
    ('/tracker/point', 'geometry_msgs/msg/PointStamped',
     '{point: {x: 0.5, y: 0.0, z: 0.0}}', 1),
    ('/tracker/pose', 'geometry_msgs/msg/PoseStamped',
     '{pose: {position: {x: 0.5}, orientation: {w: 1.0}}}', 1),
    ('/body_tracking_data', 'visualization_msgs/msg/MarkerArray', '{markers: []}', 1),
    ('/bip/trajectory', 'trajectory_msgs/msg/JointTrajectory', '{}', 1),
    ('/bip/active', 'std_msgs/msg/Bool', '{data: false}', 1),
]


@pytest.mark.parametrize('topic,msg_type,body,subs', PUB, ids=lambda v: v if
                         isinstance(v, str) and v.startswith('/') else '')
def test_topic_pub_default_qos_accepted(inputs_graph, topic, msg_type, body, subs):
    """Every subscriber of ``topic`` matches a default-QoS ``ros2 topic pub`` (``-w`` waits
    for that many matched subscriptions: an incompatible QoS never matches)."""
    body = body if body is not None else _muscle_state()
    res = te.ros2(['topic', 'pub', '--once', '-w', str(subs), '--max-wait-time-secs', '45',
                   topic, msg_type, body], inputs_graph.env, timeout=120, check=False)
    out = res.stdout + res.stderr
    assert res.returncode == 0 and 'publishing #1' in out, out
    assert 'Timed out' not in out, out


ECHO = ('/human/right_hand', '/human/tracking', '/pam/sensor', '/pam/valve_command',
        '/pam/state', '/pam/reference', '/bip/trajectory', '/bip/phase', '/bip/active',
        '/diagnostics')


@pytest.fixture(scope='module')
def echoes(handshake_graph):
    """One ``ros2 topic echo --once`` (default QoS) per output topic, all at once; then a
    new interaction (sim_partner restart) so that latched and per-interaction topics publish
    after the echoes subscribed. topic -> (exit code, output)."""
    g = handshake_graph
    procs = {t: g.start(f'echo{t.replace("/", "_")}',
                        [str(te.BIN / 'ros2'), 'topic', 'echo', '--once', '--no-daemon',
                         '--spin-time', '10', '--timeout', '150', *DEFAULT_QOS, t])
             for t in ECHO}
    time.sleep(20)                                      # 10 CLI start-ups on 2 cores
    te.ros2(['service', 'call', '/sim_partner/restart', 'std_srvs/srv/Trigger'], g.env,
            timeout=120, check=False)
    return {t: (p.wait(timeout=200), p.output()) for t, p in procs.items()}


@pytest.mark.parametrize('topic', ECHO)
def test_topic_echo_default_qos_receives(echoes, topic):
    code, out = echoes[topic]
    assert code == 0 and '---' in out, f'exit {code}:\n{out[-2000:]}'


# node, parameter, value, applied (True) or refused with a reason (False)
PARAMS_HANDSHAKE = [
    ('bip_node', 'publish_rate_hz', '5.0', True), ('bip_node', 'publish_rate_hz', '500.0', False),
    ('bip_node', 'model_path', '/nonexistent.npz', False),
    # kp is a safety parameter: changing it is an operator action (docs/SAFETY.md), refused
    # without the operator's token, with the reason
    ('pam_driver', 'kp', '2.0', False), ('pam_driver', 'rate_hz', '100.0', False),
    ('smoother', 'alpha', '0.3', True), ('smoother', 'alpha', '2.0', False),
    ('sim_plant', 'command_timeout_s', '0.1', True), ('sim_plant', 'seed', '3', False),
    ('sim_partner', 'speed', 'slow', True), ('sim_partner', 'speed', 'turbo', False),
]
PARAMS_INPUTS = [
    ('tb_point', 'timeout_s', '1.0', True), ('tb_point', 'input', 'udp', False),
    ('recorder', 'participant', 'p07', True), ('recorder', 'out_dir', '/tmp', False),
    ('replayer', 'loop', 'true', True), ('replayer', 'bag', '/nonexistent', False),
]


def _param_set(env, node, name, value, applied):
    res = te.ros2_graph(['param', 'set', '--no-daemon', '--spin-time', '3', f'/{node}', name, value],
                        env)
    out = (res.stdout + res.stderr).strip()
    if applied:
        assert 'Set parameter successful' in out, out
        got = te.ros2_graph(['param', 'get', '--no-daemon', '--spin-time', '3', f'/{node}',
                             name], env).stdout
        assert value.strip("'").lower() in got.lower(), got
    else:
        assert 'Setting parameter failed' in out, out
        reason = out.split('Setting parameter failed', 1)[1].strip(' :\n')
        assert reason, f'refused without a reason: {out}'


@pytest.mark.parametrize('node,name,value,applied', PARAMS_HANDSHAKE)
def test_param_set_handshake_nodes(handshake_graph, node, name, value, applied):
    _param_set(handshake_graph.env, node, name, value, applied)


@pytest.mark.parametrize('node,name,value,applied', PARAMS_INPUTS)
def test_param_set_input_nodes(inputs_graph, node, name, value, applied):
    _param_set(inputs_graph.env, node, name, value, applied)


CYCLE = [('deactivate', 'inactive'), ('cleanup', 'unconfigured'), ('configure', 'inactive'),
         ('activate', 'active'), ('deactivate', 'inactive'), ('shutdown', 'finalized')]


@pytest.mark.parametrize('node', ['bip_node', 'pam_driver', 'trajectory_player'])
def test_lifecycle_full_cycle(inputs_graph, node):
    """From active (autostart) through every transition to finalized, each one checked with
    ``ros2 lifecycle get``."""
    env = inputs_graph.env
    lc = ['lifecycle', 'get', '--no-daemon', '--spin-time', '3', f'/{node}']
    assert te.ros2_graph(lc, env).stdout.startswith('active'), node
    for transition, state in CYCLE:
        res = te.ros2_graph(['lifecycle', 'set', '--no-daemon', '--spin-time', '3', f'/{node}',
                             transition], env)
        assert 'Transitioning successful' in res.stdout, (transition, res.stdout, res.stderr)
        got = te.ros2_graph(lc, env).stdout
        assert got.startswith(state), (transition, got)
