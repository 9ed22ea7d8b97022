"""pip install parity: a wheel install of bip_ros (``pip install .``) serves ``ros2 run`` and
``ros2 launch`` once ``bip-ros ros2-setup`` wrote ``<prefix>/lib/bip_ros/<node>`` and
``AMENT_PREFIX_PATH`` names the prefix (README: Install)."""
from __future__ import annotations

import os
import subprocess
import sys
import sysconfig

import pytest
import tools_env as te


def _setup_py_nodes() -> tuple[str, ...]:
    """setup.py's ``NODES`` list (its console scripts), read without running setup.py."""
    import ast

    tree = ast.parse((te.REPO / 'setup.py').read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, 'id', '') == 'NODES'
                                                for t in node.targets):
            return tuple(ast.literal_eval(node.value))
    raise AssertionError('setup.py has no NODES list')


def test_wrapper_names_match_setup_py():
    """Every console script of setup.py gets a ros2 run wrapper (trajectory_player, used by
    collect.launch.py, was missing) and the tests start every one."""
    from bip_ros.cli.ros2_setup import NODES, wrapper_text

    assert tuple(NODES) == _setup_py_nodes() == te.NODES
    text = wrapper_text('bip_node', '/usr/bin/python3')
    assert text.startswith('#!/usr/bin/python3\n') and 'bip_ros.ros.nodes.bip_node' in text
    compile(text, 'bip_node', 'exec')


def test_make_ran_ros2_setup_on_the_venv():
    wrapper = os.path.join(sys.prefix, 'lib', 'bip_ros', 'bip_node')
    if not os.path.isfile(wrapper):
        if os.environ.get('CI', '').lower() == 'true':
            pytest.fail(f'CI=true: {wrapper} missing: make install runs bip-ros ros2-setup')
        pytest.skip(f'{wrapper} missing (this venv was not set up by make install)')
    assert os.access(wrapper, os.X_OK)


def test_pip_install_serves_ros2_run_and_launch(colcon_ws, make_graph, tmp_path):
    prefix = tmp_path / 'prefix'
    src = colcon_ws.root / 'src' / 'bip_ros'
    subprocess.run([sys.executable, '-m', 'pip', 'install', '-q', '--no-deps',
                    '--prefix', str(prefix), str(src)], check=True,
                   timeout=600, capture_output=True)
    site = sysconfig.get_path('purelib', vars={'base': str(prefix)})
    assert not (prefix / 'lib' / 'bip_ros' / 'bip_node').exists()    # the wheel install alone
    env = te.base_env(te.fresh_domain(), {'PYTHONPATH': site,
                                          'AMENT_PREFIX_PATH': f'{prefix}:{sys.prefix}'})
    subprocess.run([sys.executable, '-m', 'bip_ros.cli', 'ros2-setup', '--prefix', str(prefix)],
                   env=env, check=True, timeout=120, capture_output=True)
    assert te.ros2(['pkg', 'prefix', 'bip_ros'], env).stdout.strip() == str(prefix)
    listed = te.ros2(['pkg', 'executables', 'bip_ros'], env).stdout.split()
    assert all(node in listed for node in te.NODES), listed
    graph = make_graph(env)
    launch = graph.start('launch', [str(te.BIN / 'ros2'), 'launch', 'bip_ros',
                                    'handshake.launch.py'])
    seen = te.probe(['nodes', 'sim_plant', 'pam_driver', 'smoother', 'bip_node', 'sim_partner',
                     '--timeout', '120'], env, timeout=120)
    launch.sigint()
    assert launch.wait(timeout=90) == 0, launch.output()[-4000:]
    assert seen['ok'], f'{seen}\n{launch.output()[-4000:]}'
