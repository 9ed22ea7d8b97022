"""Two hosts: the tracker side (the replayer) in one network namespace, the robot side
(bip_node, smoother, pam_driver on the internal backend) in another, joined only by a veth
pair (10.99.<n>.1/.2, nothing leaves the machine), discovery range SUBNET, UDP transport only
(both namespaces share /dev/shm, so Fast DDS would otherwise talk over shared memory). The
robot side completes a handshake (phase >= 0.9) on the tracker side's hand stream.

Needs root and ``ip netns``; skipped with the reason where the sandbox refuses them.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys

import pytest
import tools_env as te


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(['ip', *args], capture_output=True, text=True, timeout=30,
                          check=check)


@pytest.fixture
def two_hosts():
    """(tracker netns, robot netns) joined by a veth pair; removed afterwards."""
    if shutil.which('ip') is None:
        pytest.skip('no `ip` command (iproute2) on this machine')
    if os.geteuid() != 0:
        pytest.skip('network namespaces need root')
    tag = f'{os.getpid() % 10000}'
    ns_t, ns_r = f'bip16t{tag}', f'bip16r{tag}'
    subnet = f'10.99.{os.getpid() % 250}'
    made = []
    try:
        for ns in (ns_t, ns_r):
            res = _ip('netns', 'add', ns, check=False)
            if res.returncode != 0:
                pytest.skip(f'`ip netns add` refused here: {res.stderr.strip()}')
            made.append(ns)
        _ip('link', 'add', f'v{tag}t', 'netns', ns_t, 'type', 'veth', 'peer', 'name',
            f'v{tag}r', 'netns', ns_r)
        for ns, dev, host in ((ns_t, f'v{tag}t', 1), (ns_r, f'v{tag}r', 2)):
            _ip('-n', ns, 'addr', 'add', f'{subnet}.{host}/24', 'dev', dev)
            _ip('-n', ns, 'link', 'set', dev, 'up', 'multicast', 'on')
            _ip('-n', ns, 'link', 'set', 'lo', 'up')
        yield ns_t, ns_r
    finally:
        for ns in made:
            _ip('netns', 'del', ns, check=False)


def _in(ns: str, cmd: list[str]) -> list[str]:
    return ['ip', 'netns', 'exec', ns, *cmd]


def _abort_stuck(procs) -> None:
    """SIGABRT to every process group still running: with PYTHONFAULTHANDLER set, each Python
    process writes the stack of every thread into its log before it dies (what a hung node
    was doing; the logs go into the failure message)."""
    for proc in procs:
        if proc.p.poll() is None:
            try:
                os.killpg(proc.pid, signal.SIGABRT)
            except ProcessLookupError:
                pass
            proc.wait(timeout=20)


def test_two_hosts_handshake(colcon_ws, make_graph, two_hosts):
    ns_t, ns_r = two_hosts
    env = colcon_ws.env(te.fresh_domain())
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET', FASTDDS_BUILTIN_TRANSPORTS='UDPv4',
               PYTHONFAULTHANDLER='1')
    graph = make_graph(env)
    ros2 = str(te.BIN / 'ros2')
    for node, extra in (('bip_node', []), ('smoother', []),
                        ('pam_driver', ['-p', 'backend:=internal'])):
        graph.start(f'robot_{node}', _in(ns_r, [ros2, 'run', 'bip_ros', node, '--ros-args',
                                                *extra]))
    graph.start('tracker_replayer', _in(ns_t, [ros2, 'run', 'bip_ros', 'replayer',
                                               '--ros-args', '-p', 'loop:=true']))
    probe = subprocess.run(_in(ns_r, [sys.executable, str(te.PROBE), 'phase', '--min', '0.9',
                                      '--timeout', '180']), env=env, capture_output=True,
                           text=True, timeout=240)
    seen = ''
    if probe.returncode != 0:
        seen = _endpoints(ns_r, env)         # discovery across the veth, or a stuck node?
        _abort_stuck(graph.procs)
    assert probe.returncode == 0, \
        f'{probe.stdout}\n{probe.stderr}\n{seen}\n{_logs(graph.procs)}'
    for proc in graph.procs:
        proc.sigint(group=True)
    codes = {p.log.name: p.wait(timeout=60) for p in graph.procs}
    if None in codes.values():
        _abort_stuck(graph.procs)
    assert set(codes.values()) == {0}, f'{codes}\n{_logs(graph.procs)}'


def _endpoints(ns: str, env: dict[str, str]) -> str:
    """What the robot side sees of the hand stream and the phase (``ros2 topic info -v``):
    the replayer's publisher missing means discovery across the veth failed; present and
    matched with no phase means bip_node is not processing (its stack follows)."""
    out = []
    for topic in ('/human/right_hand', '/bip/phase'):
        try:
            res = subprocess.run(_in(ns, [str(te.BIN / 'ros2'), 'topic', 'info', '-v',
                                          '--no-daemon', '--spin-time', '5', topic]),
                                 env=env, capture_output=True, text=True, timeout=90)
            out.append(f'--- ros2 topic info -v {topic}\n{res.stdout}{res.stderr}')
        except subprocess.TimeoutExpired:
            out.append(f'--- ros2 topic info -v {topic}: timed out')
    return '\n'.join(out)


def _logs(procs) -> str:
    return '\n'.join(f'--- {p.log.name}\n{p.output()[-6000:]}' for p in procs)
