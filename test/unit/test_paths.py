"""Where the package finds its data: its own install before any other (temporary prefixes)."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PYVER = f'python{sys.version_info.major}.{sys.version_info.minor}'


def _install(prefix: Path, data: bool = True) -> Path:
    """A fake install prefix: bip_ros/paths.py under lib/pythonX.Y/site-packages, the ament
    index marker, and (``data``) share/bip_ros/config."""
    pkg = prefix / 'lib' / PYVER / 'site-packages' / 'bip_ros'
    pkg.mkdir(parents=True)
    shutil.copy(ROOT / 'bip_ros' / 'paths.py', pkg / 'paths.py')
    marker = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages'
    marker.mkdir(parents=True)
    (marker / 'bip_ros').write_text('')
    if data:
        (prefix / 'share' / 'bip_ros' / 'config').mkdir(parents=True)
    return pkg / 'paths.py'


def _share_dir(module: Path, **env) -> str:
    """share_dir() of the module file ``module`` in a fresh interpreter with ``env``."""
    code = ('import importlib.util, json, sys\n'
            f'spec = importlib.util.spec_from_file_location("p", {str(module)!r})\n'
            'm = importlib.util.module_from_spec(spec); spec.loader.exec_module(m)\n'
            'try:\n    print(json.dumps(str(m.share_dir())))\n'
            'except FileNotFoundError:\n    print(json.dumps(None))\n')
    base = {k: v for k, v in os.environ.items()
            if k not in ('BIP_ROS_SHARE', 'AMENT_PREFIX_PATH')}
    out = subprocess.run([sys.executable, '-c', code], env={**base, **env}, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def test_an_install_reads_its_own_data_before_another_install(tmp_path):
    own = _install(tmp_path / 'ws' / 'install' / 'bip_ros')
    other = tmp_path / 'venv'
    _install(other)
    got = _share_dir(own, AMENT_PREFIX_PATH=f'{other}{os.pathsep}{own.parents[4]}')
    assert got == str(tmp_path / 'ws' / 'install' / 'bip_ros' / 'share' / 'bip_ros')


def test_bip_ros_share_wins_over_everything(tmp_path):
    own = _install(tmp_path / 'own')
    assert _share_dir(own, BIP_ROS_SHARE=str(tmp_path / 'elsewhere')) == \
        str(tmp_path / 'elsewhere')


def test_without_own_data_the_ament_index_is_used(tmp_path):
    pytest.importorskip('ament_index_python')
    own = _install(tmp_path / 'own', data=False)
    other = tmp_path / 'other'
    _install(other)
    assert _share_dir(own, AMENT_PREFIX_PATH=str(other)) == str(other / 'share' / 'bip_ros')


def test_the_source_checkout_is_found_first():
    from bip_ros import paths
    assert paths.share_dir() == ROOT
