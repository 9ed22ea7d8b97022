"""package.xml names every package the installed code imports, so ``rosdep install`` on a robot
PC leaves no node, launch file or bag tool broken (issue 16: launch, launch_ros,
ament_index_python and the bag library were missing).

Every module imported anywhere in ``bip_ros/`` and ``launch_scripts/`` (lazy imports inside
functions included) must be the standard library, bip_ros itself, a ROS package listed as an
``exec_depend``, or a Python library whose rosdep key is listed; a new import that fits none
fails here until package.xml (or the table below) says how a robot PC gets it.
"""
from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

# Python libraries -> their rosdep key in package.xml (None: no rosdep key; package.xml's
# comment tells the robot PC to pip install it).
PYTHON_KEYS = {
    'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib', 'tqdm': 'python3-tqdm',
    'rosbags': 'python3-rosbags-pip', 'mcap': None, 'mcap_ros2': None,
}
# ROS Python packages imported as modules (besides interface packages: <pkg>.msg / .srv)
ROS_MODULES = {'rclpy', 'launch', 'launch_ros', 'ament_index_python', 'rosidl_runtime_py'}


def _imports(path: Path) -> set[str]:
    """(top-level module, submodule) names ``path`` imports, as dotted strings."""
    tree = ast.parse(path.read_text(), filename=str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


def _code_imports() -> set[str]:
    files = [*REPO.joinpath('bip_ros').rglob('*.py'),
             *REPO.joinpath('launch_scripts').glob('*.py')]
    assert len(files) > 50, files          # the walk found the package
    out = set()
    for f in files:
        out |= _imports(f)
    return out


def _exec_depends() -> set[str]:
    root = ET.parse(REPO / 'package.xml').getroot()
    return {e.text.strip() for e in root.iter() if e.tag in ('exec_depend', 'depend')
            and e.text}


def test_every_import_has_a_rosdep_key_or_is_stdlib():
    deps = _exec_depends()
    missing, unknown = [], []
    for name in sorted(_code_imports()):
        top, _, rest = name.partition('.')
        if top == 'bip_ros' or top in sys.stdlib_module_names or top == '__future__':
            continue
        if rest.split('.')[0] in ('msg', 'srv', 'action') or top in ROS_MODULES:
            if top not in deps:
                missing.append(f'{name} (ROS package {top})')
        elif top in PYTHON_KEYS:
            key = PYTHON_KEYS[top]
            if key is not None and key not in deps:
                missing.append(f'{name} (rosdep key {key})')
        else:
            unknown.append(name)
    assert not missing, f'package.xml lacks exec_depend for: {missing}'
    assert not unknown, f'imports with no known rosdep key (add to package.xml): {unknown}'


def test_launch_files_and_the_bag_library_are_covered():
    """The four the issue found missing are imported and listed."""
    imported = {n.split('.')[0] for n in _code_imports()}
    deps = _exec_depends()
    for pkg in ('launch', 'launch_ros', 'ament_index_python'):
        assert pkg in imported and pkg in deps, pkg
    assert 'rosbags' in imported and PYTHON_KEYS['rosbags'] in deps
