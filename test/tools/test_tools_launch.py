"""``ros2 launch bip_ros handshake.launch.py`` on the colcon workspace: the simulated graph
reaches phase >= 0.95, then SIGINT (to the launch process or its whole process group, once or
twice) ends every node with exit 0 and leaves no Fast DDS segment in /dev/shm; ``replay:=``
plays the given bag; ``namespace:=arm1`` (and ``-r __ns:=`` on a single node) leaves no topic of
the graph global. ``collect.launch.py`` (the demonstration-collection graph, sim plant and
sim partner) starts its nodes, its player accepts ``/trajectory_player/play``, and SIGINT ends
it with exit 0.

``BIP_ROS_LAUNCH_RUNS`` (default 2) sets the repetitions of ``test_launch_repeated``;
``make test-launch10`` runs the issue's 10 of 10.
"""
from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import pytest
import tools_env as te

HANDSHAKE_NODES = {'sim_plant', 'pam_driver', 'smoother', 'bip_node', 'sim_partner'}
COLLECT_NODES = {'sim_plant', 'pam_driver', 'trajectory_player', 'sim_partner', 'recorder'}
RUNS = int(os.environ.get('BIP_ROS_LAUNCH_RUNS', '2'))


def start_handshake(ws, graph, *args: str) -> te.Proc:
    return graph.start('launch', [str(te.BIN / 'ros2'), 'launch', 'bip_ros',
                                  'handshake.launch.py', *args], cwd=graph.tmp)


def stop(proc: te.Proc, group: bool, sigints: int) -> tuple[int | None, dict[str, float]]:
    """SIGINT ``sigints`` times (0.5 s apart) to the launch process or its group; its exit
    and, per launched node, the seconds from the first SIGINT until launch reported its exit
    (read off launch's own log lines as they appear: a measurement, not asserted)."""
    t0 = time.monotonic()
    exit_s: dict[str, float] = {}
    for i in range(sigints):
        if i:
            time.sleep(0.5)
        proc.sigint(group=group)
    end = t0 + 90
    while proc.p.poll() is None and time.monotonic() < end:
        for name in te.launch_exits(proc.output()):
            exit_s.setdefault(name, round(time.monotonic() - t0, 2))
        time.sleep(0.1)
    code = proc.wait(timeout=max(1.0, end - time.monotonic()))
    for name in te.launch_exits(proc.output()):
        exit_s.setdefault(name, round(time.monotonic() - t0, 2))
    return code, exit_s


def run_once(ws, make_graph, group: bool = False, sigints: int = 1) -> dict:
    """One launch: phase >= 0.95, then stop; what happened (asserted by the callers)."""
    env = ws.env(te.fresh_domain())
    graph = make_graph(env)
    proc = start_handshake(ws, graph)
    t0 = time.monotonic()
    phase = te.probe(['phase', '--min', '0.95', '--timeout', '150'], env, timeout=150)
    reached_s = time.monotonic() - t0
    code, exit_s = stop(proc, group, sigints)
    wall_s = time.monotonic() - t0
    out = proc.output()
    time.sleep(1.0)
    return {'phase': phase, 'reached_s': reached_s, 'launch_exit': code, 'exit_s': exit_s,
            'wall_s': wall_s,
            'exits': te.launch_exits(out), 'started': te.launch_started(out),
            'orphans': te.orphan_segments(graph.shm_before, int(env['ROS_DOMAIN_ID'])), 'output': out}


def check_clean(r: dict) -> None:
    assert r['phase']['ok'], f'phase {r["phase"]}\n{r["output"][-6000:]}'
    assert set(r['started']) == HANDSHAKE_NODES, r['started']
    assert r['launch_exit'] == 0, f'launch exit {r["launch_exit"]}\n{r["output"][-6000:]}'
    assert r['exits'] == {n: 0 for n in HANDSHAKE_NODES}, r['exits']
    assert 'Traceback' not in r['output'] and 'Aborted' not in r['output']
    assert r['orphans'] == [], r['orphans']


@pytest.mark.parametrize('group,sigints', [
    (False, 1),
    # launch forwards its own SIGINT to nodes that got the group's: each sees two
    (True, 1),
    (False, 2),
    (True, 2),
], ids=['launch-1', 'group-1', 'launch-2', 'group-2'])
def test_launch_handshake_then_sigint(colcon_ws, make_graph, group, sigints):
    check_clean(run_once(colcon_ws, make_graph, group, sigints))


def test_launch_repeated(colcon_ws, make_graph, tmp_path):
    """``RUNS`` launches in a row, each reaching phase >= 0.95 and ending cleanly."""
    results = []
    for i in range(RUNS):
        r = run_once(colcon_ws, make_graph)
        results.append(r)
        (tmp_path / f'run{i}.log').write_text(r['output'])
    lines = [f'run {i}: max phase {r["phase"]["max_phase"]} after {r["reached_s"]:.0f} s, '
             f'wall {r["wall_s"]:.0f} s, launch exit {r["launch_exit"]}, node exits '
             f'{r["exits"]}, s from SIGINT to exit {r["exit_s"]}, leaked shm {r["orphans"]}, '
             f'terminate warning {"failed to terminate" in r["output"]}'
             for i, r in enumerate(results)]
    print('\n'.join(lines))
    good = [r['phase']['ok'] and r['launch_exit'] == 0 and
            r['exits'] == {n: 0 for n in HANDSHAKE_NODES} and not r['orphans'] for r in results]
    assert all(good), f'{sum(good)} of {RUNS} runs clean:\n' + '\n'.join(lines)


def _other_bag(tmp_path: Path) -> Path:
    from bip_ros.paths import default_bags_dir, natural_key

    bags = sorted((p for p in default_bags_dir().iterdir() if p.is_dir()), key=natural_key)
    src = bags[-1]                     # not the first bundled bag, the replayer's default
    dst = tmp_path / 'my_replay_bag'
    shutil.copytree(src, dst)
    return dst


def test_launch_replay_plays_the_given_bag(colcon_ws, make_graph, tmp_path):
    bag = _other_bag(tmp_path)
    env = colcon_ws.env(te.fresh_domain())
    graph = make_graph(env)
    proc = start_handshake(colcon_ws, graph, f'replay:={bag}')
    m = proc.wait_output(r'replaying \d+ samples .* of (\S+)', timeout=120)
    assert m, proc.output()[-4000:]
    stop(proc, group=False, sigints=1)
    assert 'sim_partner' not in te.launch_started(proc.output())
    assert str(bag) in m.group(0), m.group(0)


ROBOT_PREFIXES = ('/pam/', '/human/', '/bip/', '/tracker/')


def test_namespace_moves_every_topic(colcon_ws, make_graph):
    """``ros2 launch ... namespace:=arm1`` runs the handshake on ``/arm1/...`` and
    ``ros2 run ... -r __ns:=/arm2`` moves a single node's topics: none of the graph's topics
    stays global (before, ``/pam/*``, ``/human/*``, ``/bip/*`` did)."""
    env = colcon_ws.env(te.fresh_domain())
    graph = make_graph(env)
    proc = start_handshake(colcon_ws, graph, 'namespace:=arm1')
    bridge = graph.run_node('tracker_bridge', '-r', '__ns:=/arm2', '-p', 'input:=point',
                            name='bridge_arm2')
    phase = te.probe(['phase', '--min', '0.95', '--timeout', '150', '--topic',
                      '/arm1/bip/phase'], env, timeout=150)
    topics = te.ros2(['topic', 'list', '--no-daemon', '--spin-time', '5'], env).stdout.split()
    bridge.sigint(group=True)
    code, _ = stop(proc, group=False, sigints=1)
    out = proc.output()
    assert phase['ok'], f'{phase}\n{out[-4000:]}'
    for topic in ('/arm1/pam/state', '/arm1/pam/reference', '/arm1/human/right_hand',
                  '/arm1/bip/trajectory', '/arm1/bip/phase', '/arm2/human/right_hand',
                  '/arm2/tracker/point'):
        assert topic in topics, (topic, topics)
    assert not [t for t in topics if t.startswith(ROBOT_PREFIXES)], topics
    assert bridge.wait(timeout=60) == 0, bridge.output()
    assert code == 0 and te.launch_exits(out) == {n: 0 for n in HANDSHAKE_NODES}, out[-4000:]


def _play_until_accepted(env: dict[str, str], timeout_s: float) -> str:
    """``ros2 service call /trajectory_player/play`` until it answers success (the player is
    active only once configured and activated); the last answer."""
    end = time.monotonic() + timeout_s
    out = ''
    while time.monotonic() < end:
        res = te.ros2(['service', 'call', '/trajectory_player/play', 'std_srvs/srv/Trigger'],
                      env, timeout=120, check=False)
        out = res.stdout + res.stderr
        if 'success=True' in out:
            break
        time.sleep(2.0)
    return out


def test_launch_collect_starts_plays_then_sigint(colcon_ws, make_graph, tmp_path):
    env = colcon_ws.env(te.fresh_domain())
    graph = make_graph(env)
    proc = graph.start('launch', [str(te.BIN / 'ros2'), 'launch', 'bip_ros',
                                  'collect.launch.py', f'out_dir:={tmp_path / "rec"}'],
                       cwd=graph.tmp)
    nodes = te.probe(['nodes', *sorted(COLLECT_NODES), '--timeout', '120'], env, timeout=120)
    assert nodes['ok'], f'{nodes}\n{proc.output()[-4000:]}'
    answer = _play_until_accepted(env, 150.0)
    assert 'success=True' in answer and 'playing T01' in answer, \
        f'{answer}\n{proc.output()[-4000:]}'
    assert proc.wait_output(r'T01: playing -> gliding', timeout=60), proc.output()[-4000:]
    code, _ = stop(proc, group=False, sigints=1)
    out = proc.output()
    assert set(te.launch_started(out)) == COLLECT_NODES, te.launch_started(out)
    assert code == 0, f'launch exit {code}\n{out[-6000:]}'
    assert te.launch_exits(out) == {n: 0 for n in COLLECT_NODES}, te.launch_exits(out)
    assert 'Traceback' not in out and 'Aborted' not in out
    assert 'estop' not in out.lower(), out[-4000:]
