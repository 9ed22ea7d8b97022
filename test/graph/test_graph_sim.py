"""The whole graph as separate processes on a private domain, driven by sim_partner.

One graph run covers: trajectories published, measured pressures following the predicted
trajectory, recording demonstrations, reset + new interaction, SIGKILL of bip_node (driver
back to the safe pressure within the bound, restart works), SIGKILL of the recorder (bag
readable up to its last chunk, earlier bags untouched), clean shutdown. A second run checks a
partner who never moves. Tolerances are printed with the measured values (``pytest -s``).
"""
from __future__ import annotations

import signal
import subprocess
import sys
import time
import warnings

import numpy as np
import pytest

from graph_harness import running_graph, scored_samples, tree_hash

from bip_ros.graph.analysis import summarize
from bip_ros.graph.handshake import RunOptions
from bip_ros.params import MuscleSet

pytestmark = pytest.mark.graph

#: measured vs predicted trajectory during an interaction: RMSE over muscles and time
PREDICTION_RMSE_TOL_PA = 30_000.0
#: ... and relative to a robot that stays at rest, on the same samples of the same run (an
#: absolute bound alone admits a driver that does not follow: at rest scores 17-28 kPa);
#: measured 0.09-0.23 of it on this 2-core VM, a robot that does not follow scores 1
PREDICTION_VS_REST = 0.4
REST_TOL_PA = 15_000.0
#: bip_node is killed once a muscle is this far from rest (or the phase is past 0.5)
KILL_DEV_PA = 20_000.0


def _wait_active(mon, value, timeout_s, after=0.0):
    return mon.wait_for(lambda m: any(v == value and rx > after
                                      for rx, v in zip(m.active.rx, m.active.v)), timeout_s)


def _near_rest(mon, rest, since, tol):
    with mon.lock:
        rows = [(t, v) for t, v in zip(mon.state.rx, mon.state.v) if t > since]
    return bool(rows) and np.max(np.abs(rows[-1][1] - rest)) <= tol


def _near_peak(mon, rest, since):
    with mon.lock:
        phase = [v[0] for t, v in zip(mon.phase.rx, mon.phase.v) if t > since]
        dev = [np.max(np.abs(v - rest)) for t, v in zip(mon.state.rx, mon.state.v)
               if t > since][-5:]
    return (bool(phase) and phase[-1] > 0.5) or (len(dev) == 5 and min(dev) > KILL_DEV_PA)


def _rest_rmse(mon, rest, t1):
    """RMSE against the predicted trajectory of a robot that stays at ``rest``, on the samples
    ``summarize(mon, t0, t1)`` scores the measured pressures on."""
    _, _, pred, sel = scored_samples(mon, t1)
    return float(np.sqrt(np.mean((pred[sel] - rest) ** 2))) if sel.any() else float('nan')


def test_graph_with_sim_partner(tmp_path):
    rest = MuscleSet.load().rest_pa
    rec_dir = tmp_path / 'recordings'
    opts = RunOptions(speed='fast', log_dir=str(tmp_path / 'logs'))
    with running_graph(opts) as run:
        g, mon = run.g, run.mon
        g.start('recorder', {'out_dir': str(rec_dir), 'participant': 'P01', 'speed': 'fast',
                             'trajectory_id': 'graph', 'repetition': '1'})
        t0 = time.time()
        ok, msg = mon.call('/recorder/start', 20)
        assert ok, msg
        # --- interaction 1: trajectories, prediction followed
        assert _wait_active(mon, True, 15), 'no interaction started'
        time.sleep(5.0)
        t1 = time.time()
        s = summarize(mon, t0, t1)
        at_rest = _rest_rmse(mon, rest, t1)
        print('\ninteraction 1:', {k: round(v, 3) if isinstance(v, float) else v
                                   for k, v in s.items()}, f'robot at rest: {at_rest:.0f} Pa')
        assert s['n_trajectories'] >= 5
        rate = opts.publish_rate_hz                     # bip_node's default
        assert 0.6 * rate <= s['rate_trajectory_hz'] <= 1.3 * rate
        assert s['prediction_rmse_pa'] < PREDICTION_RMSE_TOL_PA
        assert s['prediction_rmse_pa'] < PREDICTION_VS_REST * at_rest, (s['prediction_rmse_pa'],
                                                                         at_rest)
        ok, msg = mon.call('/recorder/stop')
        assert ok, msg
        bag1 = rec_dir / 'demo_001'
        hash1 = tree_hash(bag1)
        # --- reset, new interaction
        t_reset = time.time()
        assert mon.call('/bip_node/reset')[0]
        assert mon.wait_for(lambda m: m.active.v and m.active.v[-1] is False, 5)
        assert mon.call('/recorder/start')[0]
        assert mon.call('/sim_partner/restart')[0]
        assert _wait_active(mon, True, 15, after=t_reset), 'no new interaction after reset'
        # --- SIGKILL bip_node mid-interaction, near the peak of the reach (phase > 0.5 or a
        # muscle more than KILL_DEV_PA from rest): driver back to rest within the bound
        t_act = time.time()
        assert mon.wait_for(lambda m: _near_peak(m, rest, t_act), 15), \
            'the reach never got near its peak'
        assert mon.call('/recorder/stop')[0]
        hash2 = tree_hash(rec_dir / 'demo_002')
        assert mon.call('/recorder/start')[0]
        with mon.lock:
            p_kill = mon.state.v[-1].copy()
            phase_kill = mon.phase.v[-1][0] if mon.phase.v else float('nan')
        t_kill = time.time()
        g.kill('bip_node', signal.SIGKILL)
        # bound: smoother trajectory timeout (1 s) + glide at half the rate limit + settling
        # of the alpha-beta smoother and PID (1.5 s)
        glide = np.max(np.abs(p_kill - rest) / (0.5 * MuscleSet.load().max_rate_pa_s))
        bound = 1.0 + glide + 1.5
        reached = mon.wait_for(lambda m: _near_rest(m, rest, t_kill, REST_TOL_PA), bound + 5)
        t_safe = time.time() - t_kill
        print(f'bip_node SIGKILL at phase {phase_kill:.3f}: max |p - rest| at kill '
              f'{np.max(np.abs(p_kill - rest)):.0f} Pa,'
              f' back within {REST_TOL_PA:.0f} Pa of rest after {t_safe:.2f} s (bound '
              f'{bound:.2f} s)')
        assert reached and t_safe <= bound
        # --- recorder SIGKILL mid-write: bag readable up to its last chunk
        time.sleep(1.0)
        g.kill('recorder', signal.SIGKILL)
        from bip_ros.io.bags import read_recording
        with warnings.catch_warnings(record=True):
            warnings.simplefilter('always')
            rec3 = read_recording(rec_dir / 'demo_003')
        print(f'killed recorder: demo_003 recovered {len(rec3.state_t)} state, '
              f'{len(rec3.hand_t)} hand messages')
        assert len(rec3.state_t) > 50
        assert tree_hash(bag1) == hash1 and tree_hash(rec_dir / 'demo_002') == hash2
        # --- restart bip_node: a new interaction works
        g.start('bip_node', {}, name='bip_node_2')
        time.sleep(4.0)
        t_restart = time.time()
        assert mon.call('/sim_partner/restart', 20)[0]
        assert _wait_active(mon, True, 20, after=t_restart), 'no interaction after restart'
    exits = run.exits
    print('exit codes:', exits)
    assert g.group_members() == []
    killed = {'bip_node', 'recorder'}
    assert all(c == 0 for n, c in exits.items() if n not in killed), exits
    # round trip: train on the recorded demonstrations, then replay a test bag through it
    model = tmp_path / 'model.npz'
    r = subprocess.run([sys.executable, '-m', 'bip_ros.cli', 'train', str(rec_dir / 'demo_001'),
                        str(rec_dir / 'demo_002'), '--out', str(model), '--quiet'],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    from bip_ros import paths
    from bip_ros.io.bags import find_bags
    bag = find_bags(paths.default_bags_dir())[0]
    r = subprocess.run([sys.executable, '-m', 'bip_ros.cli', 'evaluate', '--model', str(model),
                        str(bag), '--json', str(tmp_path / 'eval.json'), '--quiet'],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr


def test_partner_who_never_moves_leaves_robot_at_rest(tmp_path):
    rest = MuscleSet.load().rest_pa
    with running_graph(RunOptions(speed='none', log_dir=str(tmp_path / 'logs'))) as run:
        mon = run.mon
        t0 = time.time()
        time.sleep(6.0)
        s = summarize(mon, t0, time.time())
        with mon.lock:
            st = np.vstack([v for t, v in zip(mon.state.rx, mon.state.v) if t > t0])
    exits, g = run.exits, run.g
    dev = float(np.max(np.abs(st - rest)))
    print(f'\nstill partner: {s["interactions"]} interactions, max |p - rest| {dev:.0f} Pa')
    assert s['interactions'] == 0 and s['n_trajectories'] == 0
    assert dev < REST_TOL_PA
    assert all(c == 0 for c in exits.values()), exits
    assert g.group_members() == []
