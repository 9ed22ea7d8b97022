"""Three interactions in sequence through the whole graph (separate processes), with a model of
three primitives: sim_partner's ``interaction_sequence`` offers a fist bump, a high five and a
handshake one after the other (``repeat_after_s`` after each ends). Each is recognised
(``bip/interaction`` commits to the right primitive), the robot holds rest until the commit,
each is completed (phase >= 0.95) and the robot is back at rest before the next one starts.

The model is trained for the session by the user's path (``bip-ros simulate --interaction all``
then ``bip-ros train --labels-from-bags``) on 2 participants x 6 trajectories x 1 repetition
per interaction: 33 s on the 2-core VM at load ~10, 100-115 s at load ~18; on 36 new leading
partners (``bench/recognition.py``, seed 100) it commits to the right primitive in 36 of 36.
Measured values are printed (``pytest -s``).
"""
from __future__ import annotations

import bisect
import subprocess
import sys
import time

import numpy as np
import pytest

from bip_ros.graph.handshake import RunOptions, start_graph
from bip_ros.params import MuscleSet

pytestmark = pytest.mark.graph

SEQUENCE = ('fist_bump', 'high_five', 'handshake')
#: the measured pressures count as "at rest" within this (the graph test's bound)
REST_TOL_PA = 15_000.0
#: before the commit /pam/reference stays this close to where it was when the interaction
#: started (no trajectory: the smoother holds rest)
HOLD_TOL_PA = 1_000.0
COMPLETE_PHASE = 0.95


def _cli(*args: str, timeout: float = 300) -> None:
    r = subprocess.run([sys.executable, '-m', 'bip_ros.cli', *args], capture_output=True,
                       text=True, timeout=timeout)
    assert r.returncode == 0, r.stderr


@pytest.fixture(scope='session')
def library_model(tmp_path_factory):
    """A small library of the three simulated interactions, trained by the CLI."""
    d = tmp_path_factory.mktemp('library')
    t0 = time.monotonic()
    _cli('simulate', '--set', 'training', '--interaction', 'all', '--participants', '2',
         '--repetitions', '1', '--trajectories', '6', '--out', str(d / 'data'), '--quiet')
    model = d / 'lib3.npz'
    _cli('train', '--labels-from-bags', *(str(d / 'data' / n) for n in SEQUENCE),
         '--out', str(model), '--quiet')
    print(f'\nlibrary model trained in {time.monotonic() - t0:.1f} s')
    return model


def _first(series, pred, since: float):
    """(rx, value) of the first sample received after ``since`` with ``pred(value)``."""
    k = bisect.bisect_right(series.rx, since)
    return next(((rx, v) for rx, v in zip(series.rx[k:], series.v[k:]) if pred(v)),
                (None, None))


def _wait(mon, series_name: str, pred, since: float, timeout_s: float):
    found = {}

    def cond(m):
        found['x'] = _first(getattr(m, series_name), pred, since)
        return found['x'][0] is not None
    mon.wait_for(cond, timeout_s)
    return found.get('x', (None, None))


def _one_interaction(mon, name: str, since: float, rest: np.ndarray) -> dict:
    """Wait for the interaction after ``since`` and check it; its measured values."""
    t_start, _ = _wait(mon, 'active', lambda v: v is True, since, 30)
    assert t_start is not None, f'{name}: no interaction started'
    t_commit, msg = _wait(mon, 'interaction', lambda v: v[2] is not None, t_start, 20)
    assert t_commit is not None, f'{name}: never committed'
    names, prob, chosen = msg
    assert sorted(names) == sorted(SEQUENCE)
    assert abs(float(np.sum(prob)) - 1.0) < 1e-6
    assert chosen == name, f'committed to {chosen}, the partner offered {name}'
    t_end, _ = _wait(mon, 'active', lambda v: v is False, t_commit, 40)
    assert t_end is not None, f'{name}: never ended'
    with mon.lock:
        refs = [v for rx, v in zip(mon.reference.rx, mon.reference.v) if t_start <= rx < t_commit]
        phases = [v[0] for rx, v in zip(mon.phase.rx, mon.phase.v) if t_commit <= rx <= t_end]
        wrong = [v[2] for rx, v in zip(mon.interaction.rx, mon.interaction.v)
                 if t_start <= rx <= t_end and v[2] not in (None, name)]
    assert not wrong, f'{name}: also committed to {wrong[0]}'
    hold = max((float(np.max(np.abs(r - refs[0]))) for r in refs), default=0.0)
    assert refs and hold < HOLD_TOL_PA, (name, len(refs), hold)
    max_phase = max(phases, default=float('nan'))
    assert max_phase >= COMPLETE_PHASE, (name, max_phase)
    # back at rest (measured pressures) before the next interaction starts
    t_rest, _ = _wait(mon, 'state', lambda v: np.max(np.abs(v - rest)) <= REST_TOL_PA, t_end, 15)
    with mon.lock:
        k = bisect.bisect_right(mon.state.rx, t_end)
        closest = min((float(np.max(np.abs(v - rest))) for v in mon.state.v[k:]), default=None)
    assert t_rest is not None, f'{name}: robot not back at rest (closest {closest} Pa)'
    with mon.lock:
        early = [rx for rx, v in zip(mon.active.rx, mon.active.v) if t_end < rx < t_rest and v]
    assert not early, f'{name}: the next interaction started before the robot was at rest'
    return {'name': name, 'commit_after_s': round(t_commit - t_start, 2),
            'hold_pa': round(hold, 1), 'max_phase': round(max_phase, 3),
            'rest_after_end_s': round(t_rest - t_end, 2), 't_rest': t_rest}


def test_three_interactions_in_sequence_through_the_graph(tmp_path, library_model):
    rest = MuscleSet.load().rest_pa
    opts = RunOptions(speed='fast', model=str(library_model), log_dir=str(tmp_path / 'logs'),
                      partner_params={'interaction_sequence': list(SEQUENCE),
                                      'repeat_after_s': 2.0})
    since = time.time()
    g, mon = start_graph(opts)          # the first reach starts ('/sim_partner/restart')
    try:
        for name in SEQUENCE:
            row = _one_interaction(mon, name, since, rest)
            since = row.pop('t_rest')
            print(row)
    finally:
        mon.close()
        exits = g.stop()
    print('exit codes:', exits)
    assert all(c == 0 for c in exits.values()), exits
    assert g.group_members() == []
