"""Everything outside bip_ros/ros and bip_ros/graph stays ROS-free (no rclpy import)."""
import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[2] / 'bip_ros'
ROS_LAYERS = ('ros', 'graph')
FILES = sorted(p for p in PKG.rglob('*.py') if p.relative_to(PKG).parts[0] not in ROS_LAYERS)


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
    assert {'plant.py', 'pid.py', 'filter.py', 'write.py', 'read.py', 'recover.py',
            'timeseries.py', 'loopback_io.py'} <= names
