"""colcon build of bip_ros in a temporary workspace, then ``ros2 pkg`` / ``ros2 run`` on it:
every node starts, ends with exit 0 on Ctrl-C, and a bad parameter gives one line + exit 2."""
from __future__ import annotations

import pytest
import tools_env as te

#: per node: the extra ros-args of a plain start, and one out-of-range parameter
START_ARGS = {'pam_driver': ['-p', 'backend:=internal']}   # sim backend waits for sim_plant
BAD_PARAM = {
    'tracker_bridge': 'rate_hz:=-1.0', 'sim_partner': 'rate_hz:=-1.0',
    'bip_node': 'publish_rate_hz:=-1.0', 'smoother': 'rate_hz:=-5.0', 'pam_driver': 'rate_hz:=1.0',
    'sim_plant': 'rate_hz:=1.0', 'recorder': 'chunk_size:=1', 'replayer': 'rate:=0.0',
    'trajectory_player': 'rate_hz:=0.5',
}


def test_colcon_install_layout(colcon_ws):
    """colcon puts every node where ros2 run looks (setup.cfg's install_scripts) and
    ``source install/setup.bash`` puts the workspace on AMENT_PREFIX_PATH and PYTHONPATH."""
    for node in te.NODES:
        assert (colcon_ws.prefix / 'lib' / 'bip_ros' / node).is_file(), node
    assert (colcon_ws.prefix / 'share' / 'bip_ros' / 'launch' / 'handshake.launch.py').is_file()
    assert str(colcon_ws.prefix) in colcon_ws.overlay['AMENT_PREFIX_PATH'].split(':')
    assert str(colcon_ws.prefix) in colcon_ws.overlay.get('PYTHONPATH', '')


def test_pkg_executables(colcon_ws):
    env = colcon_ws.env(te.fresh_domain())
    prefix = te.ros2(['pkg', 'prefix', 'bip_ros'], env).stdout.strip()
    assert prefix == str(colcon_ws.prefix)
    listed = te.ros2(['pkg', 'executables', 'bip_ros'], env).stdout.split()
    for node in te.NODES:
        assert node in listed


@pytest.mark.parametrize('node', te.NODES)
def test_ros2_run_starts_and_stops_on_sigint(colcon_ws, make_graph, node):
    env = colcon_ws.env(te.fresh_domain())
    graph = make_graph(env)
    proc = graph.start(node, [str(te.BIN / 'ros2'), 'run', 'bip_ros', node, '--ros-args',
                              *START_ARGS.get(node, [])], cwd=graph.tmp)
    seen = te.probe(['nodes', node, '--timeout', '90'], env, timeout=90)
    assert seen['ok'], f'{node} never appeared in the graph:\n{proc.output()}'
    assert proc.p.poll() is None, proc.output()
    proc.sigint(group=True)                       # Ctrl-C in a terminal: the whole group
    code = proc.wait(timeout=60)
    assert code == 0, f'{node}: exit {code}\n{proc.output()}'
    assert 'Traceback' not in proc.output()
    assert te.orphan_segments(graph.shm_before, int(env['ROS_DOMAIN_ID'])) == []


@pytest.mark.parametrize('node', te.NODES)
def test_ros2_run_bad_parameter_one_line_exit_2(colcon_ws, tmp_path, node):
    env = colcon_ws.env(te.fresh_domain())
    res = te.ros2(['run', 'bip_ros', node, '--ros-args', '-p', BAD_PARAM[node],
                   *START_ARGS.get(node, [])], env, timeout=120, check=False)
    assert res.returncode == 2, f'{node}: exit {res.returncode}\n{res.stdout}\n{res.stderr}'
    node_lines = [ln for ln in (res.stdout + res.stderr).splitlines()
                  if ln.strip() and not ln.startswith('[ros2run]')]
    assert len(node_lines) == 1, node_lines
    assert BAD_PARAM[node].split(':=')[0] in node_lines[0]
