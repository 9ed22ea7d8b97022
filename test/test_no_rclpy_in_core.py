"""The core, io, simulator and control modules stay ROS-free (only bip_ros/nodes may use rclpy)."""
import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parent.parent / 'bip_ros'
FILES = sorted([*PKG.glob('core/**/*.py'), *PKG.glob('io/**/*.py'), *PKG.glob('sim/**/*.py'),
                *PKG.glob('control/**/*.py'), PKG / 'config.py', PKG / 'paths.py', PKG / 'cli.py'])


@pytest.mark.parametrize('path', FILES, ids=lambda p: str(p.relative_to(PKG)))
def test_module_does_not_import_rclpy(path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            mods = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            mods = [node.module or '']
        else:
            continue
        assert not any(m == 'rclpy' or m.startswith('rclpy.') for m in mods), path


def test_there_are_modules_to_check():
    names = {p.name for p in FILES}
    assert {'plant.py', 'pid.py', 'filter.py', 'bags.py'} <= names
