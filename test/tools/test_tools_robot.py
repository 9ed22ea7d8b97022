"""launch_scripts/robot.launch.py: refuses without ROS_DOMAIN_ID; with the internal backend
standing in for the valves and the replayer standing in for the tracker (its hand stream
remapped to tracker_bridge's point input) the graph runs a handshake and stops cleanly."""
from __future__ import annotations

import tools_env as te

ROBOT_NODES = {'tracker_bridge', 'bip_node', 'smoother', 'pam_driver', 'recorder'}


def test_robot_launch_refuses_without_domain_id(colcon_ws, tmp_path):
    env = colcon_ws.env(te.fresh_domain())
    env.pop('ROS_DOMAIN_ID')
    res = te.ros2(['launch', 'bip_ros', 'robot.launch.py', 'backend:=internal'], env,
                  timeout=120, check=False)
    out = res.stdout + res.stderr
    assert res.returncode != 0, out
    lines = [ln for ln in out.splitlines() if 'ROS_DOMAIN_ID' in ln]
    assert len(lines) == 1 and 'set ROS_DOMAIN_ID' in lines[0], out
    assert 'process started' not in out


def test_robot_launch_with_stand_ins(colcon_ws, make_graph, tmp_path):
    env = colcon_ws.env(te.fresh_domain())
    graph = make_graph(env)
    launch = graph.start('robot', [str(te.BIN / 'ros2'), 'launch', 'bip_ros', 'robot.launch.py',
                                   'backend:=internal', 'tracker:=point',
                                   'tracker_topic:=/tracker/point', 'record:=true',
                                   f'record_dir:={tmp_path / "rec"}'])
    seen = te.probe(['nodes', *ROBOT_NODES, '--timeout', '120'], env, timeout=120)
    assert seen['ok'], f'{seen}\n{launch.output()[-4000:]}'
    replayer = graph.run_node('replayer', '-r', '/human/right_hand:=/tracker/point',
                              '-r', '/human/tracking:=/tracker/tracking', '-p', 'loop:=true')
    phase = te.probe(['phase', '--min', '0.9', '--timeout', '150'], env, timeout=150)
    replayer.sigint(group=True)
    assert replayer.wait(timeout=60) == 0, replayer.output()
    launch.sigint()
    code = launch.wait(timeout=90)
    out = launch.output()
    assert phase['ok'], f'{phase}\n{out[-6000:]}'
    assert set(te.launch_started(out)) == ROBOT_NODES      # no simulated node
    assert code == 0 and te.launch_exits(out) == {n: 0 for n in ROBOT_NODES}, out[-6000:]
