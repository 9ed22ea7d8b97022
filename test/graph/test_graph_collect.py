"""Teach the robot end to end through the real node graph: ``bip-ros collect --sim --headless``
records 12 demonstrations (the library's 12 trajectories x 1 participant, sim_partner following
the robot), ``bip-ros train SESSION_DIR`` trains on the session, and the handshake graph with
that model (``start_graph(RunOptions(model=...))``, what ``bip-ros handshake --model`` runs)
reaches phase >= 0.95 with the robot's prediction closer to the measured pressures than the
prior mean's. A second test SIGKILLs ``bip-ros collect`` mid-demonstration and resumes: every
earlier bag byte-identical, the interrupted demonstration re-recorded.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from graph_harness import running_graph, scored_samples, tree_hash

from bip_ros import paths
from bip_ros.graph.analysis import summarize
from bip_ros.graph.handshake import RunOptions

pytestmark = pytest.mark.graph



def _library() -> Path:
    return paths.config_path('trajectories/sim_training')


def _collect(session: Path, *extra, timeout=900) -> subprocess.CompletedProcess:
    cmd = [sys.executable, '-m', 'bip_ros.cli', 'collect', str(session), '--sim', '--headless',
           '--retries', '2', *extra]     # a loaded VM may trip a driver watchdog: re-record
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


def _manifest(session: Path) -> dict:
    return json.loads((session / 'manifest.json').read_text())


def _prior_mean_rmse(mon, model_path: Path, t1: float) -> float:
    """RMSE of the measured pressures against the prior mean trajectory at the filter's phase,
    on the samples ``summarize`` scores the prediction on."""
    from bip_ros.core.model import BipModel
    model = BipModel.load(model_path)
    mean = model.mean_trajectory(201)[:, model.controlled_idx]
    grid = np.linspace(0.0, 1.0, 201)
    st_t, st, _, sel = scored_samples(mon, t1)
    with mon.lock:
        ph_t = np.asarray(mon.phase.t)
        ph = np.asarray([v[0] for v in mon.phase.v])
    phase = np.interp(st_t[sel], ph_t, ph)
    prior = np.column_stack([np.interp(phase, grid, mean[:, j]) for j in range(mean.shape[1])])
    return float(np.sqrt(np.mean((st[sel] - prior) ** 2)))


def test_collect_train_handshake(tmp_path):
    session = tmp_path / 'session'
    r = _collect(session, '--participants', 'P01', '--library', str(_library()))
    print(r.stdout[-3000:], r.stderr[-2000:])
    assert r.returncode == 0, r.stderr[-2000:]
    m = _manifest(session)
    assert len(m['demonstrations']) == 12
    assert sorted(d['trajectory_id'] for d in m['demonstrations']) == [f'T{k:02d}'
                                                                       for k in range(1, 13)]
    passed = [d for d in m['demonstrations'] if d['status'] == 'passed']
    assert len(passed) >= 10, [(d['id'], d['status'], d['checks']) for d in m['demonstrations']]
    # every bag carries the demonstration's metadata and passes the offline check
    r = subprocess.run([sys.executable, '-m', 'bip_ros.cli', 'bags', 'check',
                        *(str(session / d['bag']) for d in passed)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout
    model = tmp_path / 'out' / 'model.npz'
    model.parent.mkdir()
    r = subprocess.run([sys.executable, '-m', 'bip_ros.cli', 'train', str(session), '--out',
                        str(model), '--quiet'], capture_output=True, text=True, timeout=900)
    print(r.stdout)
    assert r.returncode == 0, r.stderr[-2000:]
    assert f'{len(passed)} demonstration(s) used' in r.stdout
    assert (tmp_path / 'out' / 'model_demonstrations.png').stat().st_size > 10_000
    # the handshake graph with that model
    with running_graph(RunOptions(model=str(model), speed='normal',
                                  log_dir=str(tmp_path / 'logs'))) as run:
        mon = run.mon
        t0 = time.time()
        reached = mon.wait_for(lambda m: bool(m.phase.v) and max(v[0] for v in m.phase.v)
                               >= 0.95, 30.0)
        time.sleep(1.0)
        t1 = time.time()
        s = summarize(mon, t0, t1)
        prior = _prior_mean_rmse(mon, model, t1)
    print(f'handshake with the session model: max phase {s["max_phase"]:.3f}, prediction '
          f'RMSE {s.get("prediction_rmse_pa", float("nan")):.0f} Pa, prior mean {prior:.0f} Pa')
    assert reached and s['max_phase'] >= 0.95
    assert s['prediction_rmse_pa'] < prior


def test_sigkill_mid_demonstration_then_resume(tmp_path):
    session = tmp_path / 'session'
    cmd = [sys.executable, '-m', 'bip_ros.cli', 'collect', str(session), '--sim', '--headless',
           '--participants', 'P01', '--library', str(_library()), '--trajectories',
           'T01,T02,T03']
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        # wait for the second demonstration to be recording (its bag in the manifest)
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline:
            try:
                m = _manifest(session)
            except (FileNotFoundError, ValueError):
                m = {}
            active = m.get('active')
            done = [d for d in m.get('demonstrations', []) if d['status'] == 'passed']
            if active and len(done) == 1 and any(d['id'] == active and d['bag']
                                                 for d in m['demonstrations']):
                break
            time.sleep(0.2)
        else:
            proc.kill()
            pytest.fail(f'the second demonstration never started: {proc.communicate()[0]}')
        time.sleep(3.0)                                  # mid-demonstration
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    # the graph's nodes outlive the killed collect (its recorder still writing the bag); the
    # resumed collect stops them (stop_leftover_graph) before it moves that bag aside
    first = done[0]
    first_bag = session / first['bag']
    before = tree_hash(first_bag)
    interrupted = active
    r = _collect(session)
    print(r.stdout[-3000:], r.stderr[-2000:])
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert f'{interrupted}: interrupted during attempt 1; re-recording' in r.stdout
    assert 'node process(es) a killed session left running' in r.stdout
    assert tree_hash(first_bag) == before
    m = _manifest(session)
    by_id = {d['id']: d for d in m['demonstrations']}
    assert all(d['status'] == 'passed' for d in by_id.values()), by_id
    # the interrupted one once more; a driver fault that clears (reported as '  aborted: ...',
    # e.g. a CPU stall at the fresh graph's start) costs one more attempt, and nothing else
    aborted = r.stdout.count('\n  aborted: ')
    assert by_id[interrupted]['attempts'] >= 2
    assert (sum(d['attempts'] for d in by_id.values())
            == first['attempts'] + 2 + (len(by_id) - 2) + aborted), (by_id, r.stdout[-3000:])
    assert any(p.name.endswith('.interrupted-1') for p in (session / 'aside').iterdir())
    assert os.path.isdir(session / by_id[interrupted]['bag'])
