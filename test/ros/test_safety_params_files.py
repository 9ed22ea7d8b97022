"""Files and start-up (issue 10 items 4 and 7): every ``--params-file`` given to a node is
checked (undeclared keys, unknown node names, wrong types; one line, exit 2), not only the
first; security requested on a Fast DDS without the plugins gives one line (exit 2 under
``Enforce``); ``bip-ros handshake`` honours ``ROS_DOMAIN_ID``."""
from __future__ import annotations

import os
import random
import subprocess
import sys
from pathlib import Path

import pytest

from bip_ros.ros.runtime import check_params_files, params_files
from bip_ros.ros.security import has_security_plugins, security_problem

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / 'config'


def _run(module, *ros_args, env=None, timeout=60):
    env = dict(os.environ if env is None else env, ROS_DOMAIN_ID=str(random.randint(10, 200)),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, '-m', f'bip_ros.ros.nodes.{module}', '--ros-args',
                           *ros_args], capture_output=True, text=True, timeout=timeout, env=env,
                          cwd=ROOT)


def _ours(res):
    return [ln for ln in res.stderr.splitlines() if ln.startswith('[ERROR] ')
            and '[rcl]' not in ln]


def test_params_files_are_read_from_every_ros_args_section():
    args = ['x', '--ros-args', '--params-file', 'a.yaml', '-p', 'k:=1', '--', 'y',
            '--params-file', 'not-ros.yaml', '--ros-args', '--params-file', 'b.yaml']
    assert params_files(args) == ['a.yaml', 'b.yaml']


SECOND = {
    'string_for_float.yaml': ('pam_driver:\n  ros__parameters:\n    kp: "2.0"\n', "'kp'"),
    'word_for_float.yaml': ('pam_driver:\n  ros__parameters:\n    kp: abc\n', "'kp'"),
    'misspelt_node.yaml': ('pam_drivr:\n  ros__parameters:\n    kp: 2.0\n', "'pam_drivr'"),
    'undeclared.yaml': ('pam_driver:\n  ros__parameters:\n    ramp_time: 60.0\n', "'ramp_time'"),
}


@pytest.mark.parametrize('name', sorted(SECOND))
def test_a_bad_second_params_file_is_refused(tmp_path, name):
    text, needle = SECOND[name]
    bad = tmp_path / name
    bad.write_text(text)
    args = ['--ros-args', '--params-file', str(CONFIG / 'muscles.yaml'), '--params-file',
            str(CONFIG / 'pam_driver.yaml'), '--params-file', str(bad)]
    line = check_params_files(args)
    assert line is not None and str(bad) in line and needle in line, line
    assert check_params_files(args[:-2]) is None        # the shipped files pass


def test_the_node_exits_2_with_one_line_on_a_bad_second_file(tmp_path):
    bad = tmp_path / 'second.yaml'
    bad.write_text(SECOND['string_for_float.yaml'][0])
    res = _run('pam_driver', '--params-file', str(CONFIG / 'pam_driver.yaml'),
               '--params-file', str(bad))
    ours = _ours(res)
    assert res.returncode == 2, res.stderr
    assert 'Traceback' not in res.stderr and len(ours) == 1 and "'kp'" in ours[0], ours


def test_security_requested_without_plugins(tmp_path):
    lib = tmp_path / 'lib'
    lib.mkdir()
    (lib / 'libfastrtps.so').write_bytes(b'\0' * 5000 + b'no plugins here')
    env = {'ROS_SECURITY_ENABLE': 'true', 'LD_LIBRARY_PATH': str(lib)}
    assert security_problem({}) is None
    assert 'WITHOUT security' in security_problem(env)
    assert 'refusing to start' in security_problem({**env, 'ROS_SECURITY_STRATEGY': 'Enforce'})
    (lib / 'libfastrtps.so').write_bytes(b'\0' * ((1 << 20) - 3) + b'builtin.PKI-DH')
    assert has_security_plugins(lib / 'libfastrtps.so')      # found across a chunk border
    assert security_problem(env) is None


def test_node_refuses_to_start_under_enforce_without_plugins(tmp_path):
    from bip_ros.ros.security import fastdds_libraries
    if not fastdds_libraries(os.environ) or any(
            has_security_plugins(p) for p in fastdds_libraries(os.environ)):
        pytest.skip('this Fast DDS has the security plugins (or none was found)')
    env = dict(os.environ, ROS_SECURITY_ENABLE='true', ROS_SECURITY_STRATEGY='Enforce',
               ROS_SECURITY_KEYSTORE=str(tmp_path / 'keystore'))
    res = _run('smoother', env=env)
    ours = _ours(res)
    assert res.returncode == 2 and len(ours) == 1 and 'security plugins' in ours[0], res.stderr


def test_handshake_honours_ros_domain_id(monkeypatch, tmp_path, capsys):
    from bip_ros.graph import handshake
    from bip_ros.graph.errors import GraphError
    from bip_ros.graph.processes import resolve_domain_id

    assert resolve_domain_id(7, {'ROS_DOMAIN_ID': '42'}) == (7, '--domain-id')
    assert resolve_domain_id(None, {'ROS_DOMAIN_ID': '42'}) == (42, 'ROS_DOMAIN_ID')
    assert resolve_domain_id(None, {}) == (None, 'random')
    with pytest.raises(ValueError, match='0..232'):
        resolve_domain_id(None, {'ROS_DOMAIN_ID': '300'})
    seen = []

    def fake_start(opts):
        seen.append(opts.domain_id)
        raise RuntimeError('not started (test)')

    monkeypatch.setattr(handshake, 'start_graph', fake_start)
    monkeypatch.setenv('ROS_DOMAIN_ID', '42')
    with pytest.raises(GraphError):
        handshake.run_handshake(handshake.RunOptions(duration_s=1.0), tmp_path)
    assert seen == [42] and 'ROS_DOMAIN_ID=42 (from ROS_DOMAIN_ID)' in capsys.readouterr().out
