"""Bad parameters at start-up: one clear line on stderr and exit code 2 (a few subprocesses)."""
from __future__ import annotations

import os
import random
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _run(module, *ros_args, timeout=60):
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.randint(10, 200)),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, '-m', f'bip_ros.nodes.{module}', '--ros-args',
                           *ros_args], capture_output=True, text=True, timeout=timeout, env=env,
                          cwd=ROOT)


@pytest.mark.parametrize('module,args,needle', [
    ('pam_driver', ['-p', 'rate_hz:=-5.0'], "'rate_hz'"),
    ('pam_driver', ['--params-file', '{bad_backend}'], "'backend'"),
    ('pam_driver', ['--params-file', '{unparseable}'], 'params file'),
    ('smoother', ['-p', 'alpha:=0.5', '-p', 'beta:=3.5'], "'alpha'/'beta'"),
])
def test_bad_parameters_exit_2_with_one_clear_line(tmp_path, module, args, needle):
    (tmp_path / 'bad_backend.yaml').write_text('pam_driver:\n  ros__parameters:\n'
                                               '    backend: warp\n')
    (tmp_path / 'unparseable.yaml').write_text('pam_driver:\n  ros__parameters:\n   kp: [\n')
    args = [a.format(bad_backend=tmp_path / 'bad_backend.yaml',
                     unparseable=tmp_path / 'unparseable.yaml') for a in args]
    res = _run(module, *args)
    ours = [ln for ln in res.stderr.splitlines() if ln.startswith('[ERROR] ') and '[rcl]' not in ln]
    print(f'\n{module} {" ".join(args)} -> rc {res.returncode}: {ours}')
    assert res.returncode == 2, res.stderr
    assert 'Traceback' not in res.stderr
    assert len(ours) == 1 and needle in ours[0]
