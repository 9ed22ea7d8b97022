"""The import contracts in .importlinter hold (layers, no cycles, ROS only in ros/ and graph/).

Runs ``lint-imports`` (PyPI: import-linter) on this checkout as a subprocess. Without
import-linter the test skips locally and fails under CI (``CI=true``), so a CI run can never
pass by not checking.
"""
from __future__ import annotations

import configparser
import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / '.importlinter'
LINT_IMPORTS = ('import sys; from importlinter.cli import lint_imports_command; '
                'sys.exit(lint_imports_command())')

#: the target layering, highest first (docs/ARCHITECTURE.md)
LAYERS = ['cli', 'experiment', 'graph', 'ros', 'sim', 'control', 'io', 'core', 'params : paths']


def require_module(name: str, package: str) -> None:
    """Skip when ``name`` is not importable, unless under CI, where that is a failure."""
    if importlib.util.find_spec(name) is not None:
        return
    msg = f'{package} is not installed (pip install -r requirements-test.txt)'
    if os.environ.get('CI', '').lower() == 'true':
        pytest.fail(f'{msg}; CI must run this check')
    pytest.skip(msg)


def contracts() -> configparser.ConfigParser:
    cfg = configparser.ConfigParser()
    cfg.read(CONFIG)
    return cfg


def lines(value: str) -> list[str]:
    return [v.strip() for v in value.strip().splitlines() if v.strip()]


def test_the_contracts_describe_the_target_architecture():
    """Guards the config itself: weakening a contract must show up in this diff too."""
    cfg = contracts()
    layers = cfg['importlinter:contract:layers']
    assert layers['type'] == 'layers' and lines(layers['containers']) == ['bip_ros']
    assert lines(layers['layers']) == LAYERS
    assert layers.getboolean('exhaustive')
    assert cfg['importlinter:contract:acyclic']['type'] == 'acyclic_siblings'
    ros_free = cfg['importlinter:contract:ros-free']
    assert ros_free['type'] == 'forbidden'
    assert cfg['importlinter'].getboolean('include_external_packages')
    assert {'rclpy', 'std_msgs', 'sensor_msgs', 'launch', 'launch_ros'} <= set(
        lines(ros_free['forbidden_modules']))
    sources = {m.removeprefix('bip_ros.') for m in lines(ros_free['source_modules'])}
    everything = {part.strip() for layer in LAYERS for part in layer.split(':')}
    assert sources == everything - {'ros', 'graph'}
    assert not any('ignore_imports' in cfg[s] for s in cfg.sections())


def test_import_contracts_are_kept():
    require_module('importlinter', 'import-linter')
    proc = subprocess.run([sys.executable, '-c', LINT_IMPORTS, '--no-cache', '--no-logo'],
                          cwd=ROOT, capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)))
    if proc.returncode:
        pytest.fail(f'lint-imports found broken contracts:\n{proc.stdout}{proc.stderr}',
                    pytrace=False)
