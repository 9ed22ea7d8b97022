"""Helpers of the tests that drive bip_ros with the real ROS 2 tools (``ros2``, ``colcon``).

- :func:`require_tools`: skip (or fail under ``CI=true``) when the tools are not installed;
- :func:`fresh_domain` / :func:`base_env`: a private ROS domain on the loopback per graph;
- :class:`Proc`: one tool or node process in its own process group, its output in a file;
- :func:`ros2`: run one ``ros2`` command to completion;
- :func:`shm_files` / :func:`orphan_segments` / :func:`clean_shm`: Fast DDS shared memory.

The tools come from the venv that runs pytest (``make`` installs them there from
``../shared/tools/ros2_jazzy_tools`` where that folder exists).
"""
from __future__ import annotations

import importlib.util
import json
import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
WHEELS = REPO.parent / 'shared' / 'tools' / 'ros2_jazzy_tools'
BIN = Path(sys.executable).parent
PROBE = Path(__file__).resolve().parent / 'graph_probe.py'
NODES = ('tracker_bridge', 'sim_partner', 'bip_node', 'smoother', 'pam_driver', 'sim_plant',
         'recorder', 'replayer', 'trajectory_player')
SHM = Path('/dev/shm')
_SHM_NAME = re.compile(r'^(sem\.)?fast(rtps|dds)_')
_used_domains: set[int] = set()


def tools_missing(colcon: bool = False) -> str | None:
    """Why the tools cannot be used here, or None."""
    missing = [m for m in ('ros2cli', 'launch_ros', 'ros2launch', 'ros2lifecycle')
               if importlib.util.find_spec(m) is None]
    if not (BIN / 'ros2').is_file():
        missing.append(str(BIN / 'ros2'))
    if colcon and not (BIN / 'colcon').is_file():
        missing.append(str(BIN / 'colcon'))
    if not missing:
        return None
    where = (f'{WHEELS} exists: run make (it installs them into the venv)' if WHEELS.is_dir()
             else f'{WHEELS} is absent (as on a user\'s clone)')
    return f'the real ROS 2 tools are not installed ({", ".join(missing)} missing); {where}'


def require_tools(colcon: bool = False) -> None:
    """Skip the test when the tools are missing; under CI=true fail instead."""
    why = tools_missing(colcon)
    if why is None:
        return
    if os.environ.get('CI', '').lower() == 'true':
        pytest.fail(f'CI=true: {why}', pytrace=False)
    pytest.skip(why)


def fresh_domain() -> int:
    """A ROS domain id no other graph of this test session uses (random base: parallel
    sessions on one machine are unlikely to collide; LOCALHOST discovery keeps it local)."""
    rng = random.SystemRandom()
    while True:
        domain = rng.randint(100, 232)
        if domain not in _used_domains and str(domain) != os.environ.get('ROS_DOMAIN_ID'):
            _used_domains.add(domain)
            return domain


def base_env(domain: int, overlay: dict[str, str] | None = None) -> dict[str, str]:
    """The environment of a tool or node: the venv's tools first on PATH, the venv's ament
    index (the tools' own packages and message packages), the given domain on the loopback;
    ``overlay`` (a sourced colcon workspace) on top."""
    env = dict(os.environ)
    for key in ('PYTHONPATH', 'COLCON_PREFIX_PATH', 'BIP_ROS_SHARE'):
        env.pop(key, None)
    env.update(PATH=f'{BIN}{os.pathsep}{env.get("PATH", "")}', AMENT_PREFIX_PATH=sys.prefix,
               ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1', RCUTILS_COLORIZED_OUTPUT='0')
    env.pop('ROS_STATIC_PEERS', None)
    if overlay:
        env.update(overlay)
    return env


def sourced_env(setup_bash: Path, env: dict[str, str]) -> dict[str, str]:
    """What ``source <ws>/install/setup.bash`` changes in ``env`` (run by bash itself)."""
    code = (f'source "{setup_bash}" > /dev/null && '
            f'"{sys.executable}" -c "import json, os; print(json.dumps(dict(os.environ)))"')
    out = subprocess.run(['bash', '-c', code], env=env, capture_output=True, text=True,
                         timeout=120, check=True).stdout
    after = json.loads(out.strip().splitlines()[-1])
    return {k: v for k, v in after.items() if env.get(k) != v and k not in ('_', 'SHLVL', 'PWD')}


class Proc:
    """A process in its own session / process group (like a terminal's foreground job), its
    stdout and stderr in ``log``. :meth:`sigint` signals the process or its whole group."""

    def __init__(self, cmd: list[str], env: dict[str, str], log: Path, cwd: Path | None = None):
        self.cmd = cmd
        self.log = log
        self._fh = open(log, 'wb')  # noqa: SIM115 - closed in wait()/kill()
        self.p = subprocess.Popen(cmd, env=env, cwd=cwd, stdout=self._fh,
                                  stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                  start_new_session=True)

    @property
    def pid(self) -> int:
        return self.p.pid

    def output(self) -> str:
        if not self._fh.closed:
            self._fh.flush()
        return self.log.read_text(errors='replace')

    def wait_output(self, pattern: str, timeout: float) -> re.Match | None:
        """Wait until ``pattern`` (a regex) appears in the output; None on timeout/exit."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = re.search(pattern, self.output())
            if m:
                return m
            if self.p.poll() is not None:
                return re.search(pattern, self.output())
            time.sleep(0.3)
        return None

    def sigint(self, group: bool = False) -> None:
        """SIGINT to the process, or to every process of its group (a terminal's Ctrl-C)."""
        if self.p.poll() is not None:
            return
        try:
            if group:
                os.killpg(self.p.pid, signal.SIGINT)
            else:
                self.p.send_signal(signal.SIGINT)
        except ProcessLookupError:
            pass

    def wait(self, timeout: float) -> int | None:
        """The exit code, or None if still running after ``timeout``."""
        try:
            return self.p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None
        finally:
            if self.p.poll() is not None:
                self._fh.close()

    def kill(self) -> None:
        """SIGKILL the whole group (tear-down of a test that failed); idempotent."""
        try:
            os.killpg(self.p.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        try:
            self.p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pass
        self._fh.close()


def ros2(args: list[str], env: dict[str, str], timeout: float = 90.0,
         check: bool = True) -> subprocess.CompletedProcess:
    """Run ``ros2 <args>`` to completion (stdout + stderr as text)."""
    res = subprocess.run([str(BIN / 'ros2'), *args], env=env, capture_output=True, text=True,
                         timeout=timeout, stdin=subprocess.DEVNULL)
    if check and res.returncode != 0:
        raise AssertionError(f'ros2 {" ".join(args)} exited {res.returncode}:\n'
                             f'{res.stdout}\n{res.stderr}')
    return res


def ros2_graph(args: list[str], env: dict[str, str], timeout: float = 120.0,
               tries: int = 4) -> subprocess.CompletedProcess:
    """``ros2 <args>`` for a verb that looks a node up first (param, lifecycle): retried
    while it answers "Node not found" (discovery within --spin-time on a loaded machine)."""
    for _ in range(tries):
        res = ros2(args, env, timeout=timeout, check=False)
        if 'Node not found' not in res.stdout + res.stderr:
            break
    return res


def probe(args: list[str], env: dict[str, str], timeout: float = 120.0) -> dict:
    """Run graph_probe.py (an rclpy helper of these tests); its JSON answer."""
    res = subprocess.run([sys.executable, str(PROBE), *args], env=env, capture_output=True,
                         text=True, timeout=timeout + 30, stdin=subprocess.DEVNULL)
    lines = [ln for ln in res.stdout.splitlines() if ln.startswith('{')]
    if not lines:
        raise AssertionError(f'graph_probe {args} gave no answer (exit {res.returncode}):\n'
                             f'{res.stdout}\n{res.stderr}')
    return json.loads(lines[-1])


def shm_files() -> set[str]:
    """Names of the Fast DDS files in /dev/shm now."""
    try:
        return {p.name for p in SHM.iterdir() if _SHM_NAME.match(p.name)}
    except OSError:
        return set()


def _mapped_shm() -> set[str]:
    """Fast DDS files of /dev/shm that a live process maps or holds open."""
    names = set()
    for proc in Path('/proc').iterdir():
        if not proc.name.isdigit():
            continue
        try:
            for line in (proc / 'maps').read_text().splitlines():
                if '/dev/shm/' in line:
                    names.add(line.rsplit('/dev/shm/', 1)[1].split(' ')[0])
            for fd in (proc / 'fd').iterdir():
                target = os.readlink(fd)
                if target.startswith('/dev/shm/'):
                    names.add(target[len('/dev/shm/'):])
        except OSError:
            continue
    return names


def domain_ports(domain: int) -> range:
    """The ports (UDP, and the Fast DDS shared-memory port segments named after them) that the
    default port mapping gives ``domain``: 7400 + 250 * domain and the 250 after it."""
    base = 7400 + 250 * domain
    return range(base, base + 250)


def orphan_segments(before: set[str], domain: int | None = None) -> list[str]:
    """Fast DDS files created since ``before`` that no live process uses: what our exited
    processes left behind (other sessions' live graphs on this machine are not counted).

    With ``domain``, port files count only if they are that domain's ports (other sessions'
    graphs come and go on other domains while a test runs); the per-participant segments
    (random names, not attributable to a domain) always count.

    A port's bare data file, left without its ``_el`` / ``_mutex`` lock files, is not a leak:
    the installed Fast DDS (2.14) sometimes leaves it on a clean exit, a bare rclpy node
    included (5 of 12 runs here); its name is fixed by the domain and participant index, so the
    next participant on that port opens and reinitialises it and such files cannot pile up.
    What a killed process leaves (the lock files, the participant segments) is counted."""
    now = shm_files()
    new = now - before
    if domain is not None:
        ports = domain_ports(domain)
        new = {n for n in new
               if not (m := re.search(r'port(\d+)', n)) or int(m[1]) in ports}
    if not new:
        return []
    used = _mapped_shm()
    orphans = []
    for name in sorted(new - used):
        base = name[len('sem.'):] if name.startswith('sem.') else name
        base = re.sub(r'(_el|_mutex)$', '', base)
        if base in used or f'{base}_el' in used:
            continue
        released_port = (name == base and re.fullmatch(r'fastrtps_port\d+', name)
                         and not any(c in now for c in (f'{name}_el', f'{name}_mutex',
                                                        f'sem.{name}_mutex')))
        if not released_port:
            orphans.append(name)
    return orphans


def clean_shm(env: dict[str, str]) -> None:
    """``fastdds shm clean`` (after a SIGKILL the killed processes' segments stay)."""
    tool = BIN / 'fastdds'
    if tool.is_file():
        subprocess.run([str(tool), 'shm', 'clean'], env=env, capture_output=True, timeout=60)


_EXIT = re.compile(r'\[(?P<proc>\w+)-\d+\]: process (?P<how>has finished cleanly|has died)'
                   r' \[pid \d+(?:, exit code (?P<code>-?\d+))?')


def launch_exits(output: str) -> dict[str, int]:
    """Exit code per launched process from ``ros2 launch``'s own log lines."""
    exits = {}
    for m in _EXIT.finditer(output):
        exits[m['proc']] = 0 if m['how'] == 'has finished cleanly' else int(m['code'] or -999)
    return exits


def launch_started(output: str) -> list[str]:
    """Names of the processes ``ros2 launch`` started."""
    return re.findall(r'\[INFO\] \[(\w+)-\d+\]: process started with pid', output)
