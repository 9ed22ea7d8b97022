"""Fixtures of the ros2tools tests: the colcon workspace, per-test graphs and their clean-up.

Every test here is marked ``ros2tools`` (registered in test/conftest.py) and skips with the
reason when the real ROS 2 tools are not installed (fails instead under ``CI=true``).
"""
from __future__ import annotations

import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import tools_env as te


def pytest_collection_modifyitems(config, items):
    here = Path(__file__).resolve().parent
    for item in items:
        if here in Path(str(item.fspath)).resolve().parents:
            item.add_marker(pytest.mark.ros2tools)


def _source_files(repo: Path) -> list[str]:
    """The package's files as a fresh clone has them (tracked + untracked, not ignored)."""
    try:
        out = subprocess.run(['git', '-C', str(repo), 'ls-files', '-co', '--exclude-standard'],
                             capture_output=True, text=True, check=True, timeout=60).stdout
        return [f for f in out.splitlines() if (repo / f).is_file()]
    except (OSError, subprocess.CalledProcessError):
        skip = {'.venv', '.git', 'build', 'install', 'log', 'out', '__pycache__'}
        return [str(p.relative_to(repo)) for p in repo.rglob('*')
                if p.is_file() and not skip & set(p.relative_to(repo).parts)]


@dataclass
class Workspace:
    """A colcon workspace with bip_ros built into ``root/install``; ``overlay``: what
    ``source install/setup.bash`` sets."""
    root: Path
    overlay: dict[str, str] = field(default_factory=dict)
    build_log: str = ''

    @property
    def prefix(self) -> Path:
        return self.root / 'install' / 'bip_ros'

    def env(self, domain: int) -> dict[str, str]:
        return te.base_env(domain, self.overlay)


@pytest.fixture(scope='session')
def colcon_ws(tmp_path_factory) -> Workspace:
    """bip_ros copied to ``<tmp>/src/bip_ros`` and built by ``colcon build`` (once)."""
    te.require_tools(colcon=True)
    root = tmp_path_factory.mktemp('colcon_ws')
    src = root / 'src' / 'bip_ros'
    for rel in _source_files(te.REPO):
        dst = src / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(te.REPO / rel, dst)
    env = te.base_env(te.fresh_domain())
    res = subprocess.run([str(te.BIN / 'colcon'), 'build', '--event-handlers',
                          'console_direct+'], cwd=root, env=env, capture_output=True, text=True,
                         timeout=600, stdin=subprocess.DEVNULL)
    assert res.returncode == 0, f'colcon build failed:\n{res.stdout[-4000:]}\n{res.stderr[-4000:]}'
    overlay = te.sourced_env(root / 'install' / 'setup.bash', env)
    return Workspace(root, overlay, res.stdout + res.stderr)


class Graph:
    """The processes one test starts; all SIGKILLed (and their shm cleaned) at tear-down."""

    def __init__(self, tmp: Path, env: dict[str, str]):
        self.tmp = tmp
        self.env = env
        self.procs: list[te.Proc] = []
        self.shm_before = te.shm_files()

    def start(self, name: str, cmd: list[str], env: dict[str, str] | None = None,
              cwd: Path | None = None) -> te.Proc:
        proc = te.Proc(cmd, env or self.env, self.tmp / f'{name}.log', cwd=cwd)
        self.procs.append(proc)
        return proc

    def run_node(self, node: str, *ros_args: str, name: str | None = None) -> te.Proc:
        """``ros2 run bip_ros <node> --ros-args <ros_args>``."""
        args = ['--ros-args', *ros_args] if ros_args else []
        return self.start(name or node, [str(te.BIN / 'ros2'), 'run', 'bip_ros', node, *args])

    def close(self) -> None:
        killed = False
        for proc in self.procs:
            if proc.p.poll() is None:
                killed = True
            proc.kill()
        if killed:
            te.clean_shm(self.env)


@pytest.fixture
def make_graph(tmp_path):
    """``make_graph(env)`` -> a :class:`Graph` on ``env``, closed after the test."""
    graphs = []

    def make(env):
        graph = Graph(tmp_path, env)
        graphs.append(graph)
        return graph

    yield make
    for graph in graphs:
        graph.close()
