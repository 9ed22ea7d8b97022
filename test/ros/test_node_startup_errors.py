"""Bad parameters at start-up: one clear line on stderr and exit code 2 (a few subprocesses)."""
from __future__ import annotations

import os
import random
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _run(module, *ros_args, timeout=60):
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.randint(10, 200)),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, '-m', f'bip_ros.ros.nodes.{module}', '--ros-args',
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


def _write_model(path, edit):
    """The default model with ``edit(header, arrays)`` applied, saved to ``path``."""
    import json

    import numpy as np

    from bip_ros import paths
    with np.load(paths.default_model_path()) as data:
        arrays = {k: np.array(data[k]) for k in data.files}
    header = json.loads(arrays['header'].astype(np.uint8).tobytes().decode())
    edit(header, arrays)
    arrays['header'] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    np.savez(path, **arrays)
    return path


def _drop_last_muscle(header, arrays):
    nb = header['bases'][-1]['n_basis']
    for key in ('dof_names', 'units', 'bases'):
        header[key] = header[key][:-1]
    for key in ('offset', 'scale', 'noise_var'):
        arrays[key] = arrays[key][:-1]
    arrays['mean_w'] = arrays['mean_w'][:-nb]
    arrays['cov_w'] = arrays['cov_w'][:-nb, :-nb]


def _rename_muscle(header, arrays):
    header['dof_names'][3] = 'biceps_extra'


def _version_2(header, arrays):
    header['format_version'] = 3


def _write(path, content):
    (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)
    return path


BAD_FILES = {
    'corrupt.npz': lambda p: _write(p, b'PK\x03\x04 this is not a model' * 10),
    'not_a_zip.npz': lambda p: _write(p, 'hello\n'),
    'fewer_muscles.npz': lambda p: _write_model(p, _drop_last_muscle),
    'renamed_muscle.npz': lambda p: _write_model(p, _rename_muscle),
    'version_2.npz': lambda p: _write_model(p, _version_2),
    'bip_wrong_type.yaml': lambda p: _write(p, 'bip_node:\n  ros__parameters:\n'
                                                  '    publish_rate_hz: fast\n'),
    'smoother_wrong_type.yaml': lambda p: _write(p, 'smoother:\n  ros__parameters:\n'
                                                       '    alpha: [0.5]\n'),
    'tracker_bad_input.yaml': lambda p: _write(p, 'tracker_bridge:\n  ros__parameters:\n'
                                                     '    input: kinect\n'),
    'tracker_bad_axes.yaml': lambda p: _write(p, 'tracker_bridge:\n  ros__parameters:\n'
                                                    "    axes: ['x', 'x', 'z']\n"),
}


@pytest.mark.parametrize('module,args,needle', [
    ('bip_node', ['-p', 'model_path:={corrupt.npz}'], 'not a bip_ros model file'),
    ('bip_node', ['-p', 'model_path:={not_a_zip.npz}'], 'not a bip_ros model file'),
    ('bip_node', ['-p', 'model_path:={fewer_muscles.npz}'], 'model has 26 controlled DoFs, '
                                                            'expected 27'),
    ('bip_node', ['-p', 'model_path:={renamed_muscle.npz}'], "'biceps_extra'"),
    ('bip_node', ['-p', 'model_path:={version_2.npz}'], 'format version 3'),
    ('bip_node', ['-p', 'model_path:={missing.npz}'], 'no such model file'),
    ('bip_node', ['--params-file', '{bip_wrong_type.yaml}'], "'publish_rate_hz'"),
    ('smoother', ['--params-file', '{smoother_wrong_type.yaml}'], "'alpha'"),
    ('tracker_bridge', ['--params-file', '{tracker_bad_input.yaml}'], "'input'"),
    ('tracker_bridge', ['--params-file', '{tracker_bad_axes.yaml}'], 'static transform'),
])
def test_bad_model_and_parameter_files_exit_2_with_one_clear_line(tmp_path, module, args,
                                                                  needle):
    """A corrupt model, a model for another muscle set / DoF count / format version, a params
    file with a wrong type: the node (bip_node configures itself at start) exits 2 with one
    line naming the mismatch instead of sitting there unconfigured."""
    files = {name: str(make(tmp_path / name)) for name, make in BAD_FILES.items()}
    files['missing.npz'] = str(tmp_path / 'missing.npz')
    args = [_subst(a, files) for a in args]
    res = _run(module, *args)
    ours = [ln for ln in res.stderr.splitlines() if ln.startswith('[ERROR] ') and '[rcl]' not in ln]
    print(f'\n{module} {" ".join(args)} -> rc {res.returncode}: {ours}')
    assert res.returncode == 2, res.stderr
    assert 'Traceback' not in res.stderr
    assert len(ours) == 1 and needle in ours[0], ours


def _subst(arg, files):
    for name, path in files.items():
        arg = arg.replace('{' + name + '}', path)
    return arg


@pytest.mark.parametrize('module,args', [
    ('pam_driver', ['-p', 'rate_hz:=-5.0']),           # refused by the spec in the constructor
    ('pam_driver', ['--params-file', '{unparseable}']),  # refused by rcl before any node
    ('bip_node', ['-p', 'model_path:=/nonexistent/model.npz']),  # configure fails
])
def test_startup_errors_are_logged_through_rcutils_under_the_node_name(tmp_path, module, args):
    """The one line is an rcutils log line (``[ERROR] [stamp] [<node>]: ...``), not a bare
    print: the node name is in it (and, once the node exists, it goes to /rosout too)."""
    (tmp_path / 'unparseable.yaml').write_text('pam_driver:\n  ros__parameters:\n   kp: [\n')
    res = _run(module, *[a.format(unparseable=tmp_path / 'unparseable.yaml') for a in args])
    ours = [ln for ln in res.stderr.splitlines() if ln.startswith('[ERROR] ') and '[rcl]' not in ln]
    assert res.returncode == 2, res.stderr
    assert len(ours) == 1 and f'] [{module}]: ' in ours[0], ours
