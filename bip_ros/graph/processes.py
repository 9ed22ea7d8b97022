"""The node processes of one graph run: command lines with the package's params files, start
and stop of one process group on a private ``ROS_DOMAIN_ID`` (with
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``), and the clean-up of Fast DDS shared memory.

Stopping sends SIGINT, waits, then SIGTERM/SIGKILL to stragglers and SIGKILL to anything else
left in the group. Nothing here imports rclpy: the nodes run as ``python -m
bip_ros.ros.nodes.X`` children.
"""
from __future__ import annotations

import ctypes
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from bip_ros import paths

__all__ = ['GRAPH_NODES', 'EXTRA_PARAMS', 'params_files', 'node_command', 'Child', 'Graph',
           'clean_shm', 'resolve_domain_id']

GRAPH_NODES = ('sim_plant', 'pam_driver', 'smoother', 'bip_node')
#: extra params files per node (before its own config/<node>.yaml)
EXTRA_PARAMS = {'sim_plant': ['plant'], 'pam_driver': [], 'sim_partner': ['sim_partner']}


def params_files(node: str) -> list[Path]:
    """``config/muscles.yaml`` + extras + ``config/<node>.yaml`` (those that exist)."""
    names = ['muscles', *EXTRA_PARAMS.get(node, []), node]
    out: list[Path] = []
    for n in names:
        p = paths.config_path(n)
        if p.is_file() and p not in out:
            out.append(p)
    return out


def node_command(node: str, params: dict | None = None,
                 overrides_file: Path | None = None) -> list[str]:
    """The command line of one node. ``params`` override the files' values.

    rcl gives a params file's ``<node>:`` entries precedence over ``-p`` (which counts as
    ``/**``), so overrides go into ``overrides_file`` (written here, passed last) when given,
    else as ``-p`` (enough for parameters the files do not set).
    """
    cmd = [sys.executable, '-m', f'bip_ros.ros.nodes.{node}', '--ros-args']
    for p in params_files(node):
        cmd += ['--params-file', str(p)]
    if params and overrides_file is not None:
        import yaml
        overrides_file.write_text(yaml.safe_dump({node: {'ros__parameters': dict(params)}}))
        cmd += ['--params-file', str(overrides_file)]
    else:
        for k, v in (params or {}).items():
            cmd += ['-p', f'{k}:={_ros_value(v)}']
    return cmd


def _ros_value(v) -> str:
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return '[' + ','.join(_ros_value(x) for x in v) + ']'
    return str(v)


def _child_setup() -> None:  # pragma: no cover - runs in the child
    """Children die with the launcher (Linux PR_SET_PDEATHSIG), so none is left orphaned."""
    try:
        libc = ctypes.CDLL('libc.so.6', use_errno=True)
        libc.prctl(1, signal.SIGTERM, 0, 0, 0)   # PR_SET_PDEATHSIG
    except OSError:
        pass


@dataclass
class Child:
    """One started node process: its name, command line, Popen handle and log file."""

    name: str
    cmd: list[str]
    proc: subprocess.Popen
    log: Path


def resolve_domain_id(given: int | None, environ=None) -> tuple[int | None, str]:
    """The domain a ``bip-ros handshake`` run uses, and where it came from: ``given``
    (``--domain-id``), else the user's ``ROS_DOMAIN_ID`` when it is set (0..232), else None
    (:class:`Graph` picks a random private one). Raises ValueError on an unusable
    ``ROS_DOMAIN_ID``."""
    if given is not None:
        return int(given), '--domain-id'
    raw = (os.environ if environ is None else environ).get('ROS_DOMAIN_ID', '').strip()
    if not raw:
        return None, 'random'
    try:
        value = int(raw)
    except ValueError:
        raise ValueError(f'ROS_DOMAIN_ID={raw!r} is not an integer') from None
    if not 0 <= value <= 232:
        raise ValueError(f'ROS_DOMAIN_ID={value} must lie in 0..232')
    return value, 'ROS_DOMAIN_ID'


class Graph:
    """The node processes of one run, in one process group, on a private domain."""

    def __init__(self, domain_id: int | None = None, log_dir: Path | None = None) -> None:
        self.domain_id = int(domain_id) if domain_id is not None else random.randint(10, 200)
        self.log_dir = Path(log_dir) if log_dir else Path(os.environ.get('TMPDIR', '/tmp')) / \
            f'bip_ros_graph_{os.getpid()}_{self.domain_id}'
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.children: dict[str, Child] = {}
        self.pgid: int | None = None
        self.env = dict(os.environ, ROS_DOMAIN_ID=str(self.domain_id),
                        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
        self.env.pop('ROS_LOCALHOST_ONLY', None)

    def start(self, node: str, params: dict | None = None, name: str | None = None) -> Child:
        name = name or node
        cmd = node_command(node, params, self.log_dir / f'{name}.params.yaml')
        log = self.log_dir / f'{name}.log'
        fh = open(log, 'ab')
        kw = dict(process_group=self.pgid if self.pgid is not None else 0)
        proc = subprocess.Popen(cmd, env=self.env, stdout=fh, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, **kw)
        fh.close()
        if self.pgid is None:
            self.pgid = proc.pid
        child = Child(name, cmd, proc, log)
        self.children[name] = child
        return child

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        child = self.children[name]
        if child.proc.poll() is None:
            child.proc.send_signal(sig)
        child.proc.wait(timeout=10)

    def alive(self) -> dict[str, bool]:
        return {n: c.proc.poll() is None for n, c in self.children.items()}

    def require_started(self, ready: bool, not_ready: str, what: str = 'graph',
                        error: type[Exception] = RuntimeError) -> None:
        """Raise ``error`` when a node has exited (naming them) or, all alive, when ``ready``
        is false (saying ``not_ready``); the message ends with the log folder."""
        dead = [n for n, a in self.alive().items() if not a]
        if dead or not ready:
            why = f'exited: {", ".join(dead)}' if dead else not_ready
            raise error(f'{what} did not start ({why}); logs in {self.log_dir}')

    def stop(self, timeout_s: float = 8.0) -> dict[str, int | None]:
        """SIGINT every child, wait, then SIGTERM and SIGKILL stragglers; clean shared memory.

        Returns the exit codes by name (negative: killed by that signal)."""
        for c in self.children.values():
            if c.proc.poll() is None:
                try:
                    c.proc.send_signal(signal.SIGINT)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + timeout_s
        for sig, wait in ((None, timeout_s), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
            if sig is not None:
                for c in self.children.values():
                    if c.proc.poll() is None:
                        c.proc.send_signal(sig)
                deadline = time.monotonic() + wait
            for c in self.children.values():
                try:
                    c.proc.wait(timeout=max(deadline - time.monotonic(), 0.01))
                except subprocess.TimeoutExpired:
                    pass
            if all(c.proc.poll() is not None for c in self.children.values()):
                break
        if self.pgid is not None:   # anything else left in the group (grandchildren)
            try:
                os.killpg(self.pgid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        clean_shm()
        return {n: c.proc.returncode for n, c in self.children.items()}

    def group_members(self) -> list[int]:
        """Live processes still in the graph's process group."""
        if self.pgid is None:
            return []
        out = []
        for d in Path('/proc').iterdir():
            if not d.name.isdigit():
                continue
            try:
                if os.getpgid(int(d.name)) == self.pgid:
                    stat = (d / 'stat').read_text()
                    if stat.rsplit(')', 1)[1].split()[0] != 'Z':
                        out.append(int(d.name))
            except (ProcessLookupError, PermissionError, OSError):
                continue
        return out


def clean_shm() -> int:
    """``fastdds shm clean`` if on PATH, else remove Fast DDS files in /dev/shm that no live
    process has open or mapped (left by killed nodes). Returns the number of files removed."""
    tool = shutil.which('fastdds')
    if tool:
        subprocess.run([tool, 'shm', 'clean'], capture_output=True, timeout=30, check=False)
        return -1
    shm = Path('/dev/shm')
    cands = [p for p in shm.glob('*fastrtps_*')] if shm.is_dir() else []
    if not cands:
        return 0
    used: set[str] = set()
    for d in Path('/proc').iterdir():
        if not d.name.isdigit():
            continue
        try:
            for line in (d / 'maps').read_text().splitlines():
                if '/dev/shm/' in line:
                    used.add(line.split(None, 5)[-1].replace(' (deleted)', ''))
            for fd in (d / 'fd').iterdir():
                target = os.readlink(fd)
                if target.startswith('/dev/shm/'):
                    used.add(target)
        except (OSError, PermissionError):
            continue
    removed = 0
    for p in cands:
        if str(p) not in used:
            try:
                p.unlink()
                removed += 1
            except OSError:
                pass
    return removed
