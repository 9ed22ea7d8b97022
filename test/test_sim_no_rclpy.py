"""The simulator and control modules stay ROS-free."""
import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parent.parent / 'bip_ros'
FILES = sorted([*PKG.glob('sim/**/*.py'), *PKG.glob('control/**/*.py'), PKG / 'config.py'])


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
    assert any(p.name == 'plant.py' for p in FILES) and any(p.name == 'pid.py' for p in FILES)
