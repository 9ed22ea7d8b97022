"""Signals: a second SIGINT / SIGTERM while a node closes (a double Ctrl-C, ``ros2 launch``
forwarding SIGINT after the process group got one) never aborts it (a few subprocesses)."""
from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _start(module: str, *ros_args: str) -> tuple[subprocess.Popen, list[str]]:
    """The node as a process in its own process group; its output lines collected."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.randint(10, 200)),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONPATH=str(ROOT),
               PYTHONUNBUFFERED='1', RCUTILS_LOGGING_BUFFERED_STREAM='0')
    proc = subprocess.Popen([sys.executable, '-m', f'bip_ros.ros.nodes.{module}', '--ros-args',
                             *ros_args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env=env, cwd=ROOT, start_new_session=True)
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True).start()
    return proc, lines


def _wait_for(lines: list[str], needle: str, proc: subprocess.Popen, timeout: float = 60.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        if any(needle in ln for ln in lines):
            return
        time.sleep(0.1)
    raise AssertionError(f'no {needle!r} within {timeout} s: {"".join(lines)[-2000:]}')


def _hammer(proc: subprocess.Popen, sig: int, group: bool, timeout: float = 60.0) -> int:
    """Send ``sig`` (to the process or its whole group) every few ms until it exits."""
    deadline = time.monotonic() + timeout
    while proc.poll() is None and time.monotonic() < deadline:
        try:
            (os.killpg if group else os.kill)(proc.pid, sig)
        except ProcessLookupError:
            break
        time.sleep(0.003)
    return proc.wait(timeout=10)


INTERNAL = ('-p', 'backend:=internal')


@pytest.mark.parametrize('module,args,ready,sig,group', [
    ('pam_driver', INTERNAL, 'backend', signal.SIGINT, False),
    ('pam_driver', INTERNAL, 'backend', signal.SIGINT, True),
    ('smoother', (), None, signal.SIGTERM, True),
])
def test_repeated_signals_during_close_exit_0(module, args, ready, sig, group):
    """Signals sent again and again until the node has gone: exit 0, no abort."""
    proc, lines = _start(module, *args)
    try:
        if ready:
            _wait_for(lines, ready, proc)
            time.sleep(1.0)
        else:
            time.sleep(3.0)
        code = _hammer(proc, sig, group)
    finally:
        if proc.poll() is None:
            proc.kill()
    time.sleep(0.2)
    out = ''.join(lines)
    print(f'\n{module} {signal.Signals(sig).name} group={group} -> {code}')
    assert code == 0, out[-3000:]
    assert 'terminate called' not in out and 'Traceback' not in out, out[-3000:]
