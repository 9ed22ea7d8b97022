"""bip_ros.io.session: the plan (seeded order), statuses, atomic manifest, participant ids,
resume after a kill (finished bags untouched, the interrupted attempt moved aside)."""
from __future__ import annotations

import hashlib
import json
import os

import pytest

from bip_ros.io.session import (MANIFEST, Session, SessionError, is_session,
                                validate_participant)

TRAJ = [f'T{k:02d}' for k in range(1, 13)]


def tree_hash(path):
    h = hashlib.sha256()
    for f in sorted(p for p in path.rglob('*') if p.is_file()):
        h.update(str(f.relative_to(path)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def fake_bag(session, name, size=1000):
    """What the recorder leaves: a directory with an mcap and metadata."""
    path = session.bags_dir / name
    path.mkdir()
    (path / f'{name}_0.mcap').write_bytes(os.urandom(size))
    (path / 'metadata.yaml').write_text('rosbag2_bagfile_information: {}\n')
    return path


def new(tmp_path, **kw):
    tmp_path.mkdir(parents=True, exist_ok=True)
    lib = tmp_path / 'lib.yaml'
    lib.write_text('format: bip_ros.trajectory_library\n')
    cfg = tmp_path / 'muscles.yaml'
    cfg.write_text('x: 1\n')
    args = dict(participants=['P01', 'P02'], trajectories=TRAJ[:3], repetitions=2, seed=7,
                library=lib, config_files=[cfg])
    args.update(kw)
    return Session.create(tmp_path / 'session', **args)


def test_plan_order_is_seeded_and_complete(tmp_path):
    s = new(tmp_path)
    assert len(s.demos) == 2 * 3 * 2
    assert [d.participant for d in s.demos] == ['P01'] * 6 + ['P02'] * 6
    cells = {(d.participant, d.trajectory_id, d.repetition) for d in s.demos}
    assert len(cells) == 12
    again = new(tmp_path / 'b')
    other = new(tmp_path / 'c', seed=8)
    assert [d.id for d in again.demos] == [d.id for d in s.demos]
    assert [d.id for d in other.demos] != [d.id for d in s.demos]
    m = json.loads((s.root / MANIFEST).read_text())
    assert m['library']['sha256'] == hashlib.sha256(b'format: bip_ros.trajectory_library\n'
                                                    ).hexdigest()
    assert (s.root / 'library.yaml').read_text().startswith('format:')
    assert m['config']['muscles.yaml']['file'] == 'config/muscles.yaml'
    assert is_session(s.root) and not is_session(tmp_path)


@pytest.mark.parametrize('pid', ['P/01', '../P01', '..', '', 'a b', '.hidden', 'x' * 65,
                                 'P01\n'])
def test_participant_ids_with_path_characters_are_refused(tmp_path, pid):
    with pytest.raises(SessionError) as err:
        new(tmp_path, participants=[pid])
    assert '\n' not in str(err.value) and 'no path characters' in str(err.value)
    assert not (tmp_path / 'session').exists()
    assert validate_participant('P01_a.b-2') == 'P01_a.b-2'


def test_bad_arguments_and_folders(tmp_path):
    with pytest.raises(SessionError, match='each once'):
        new(tmp_path, participants=['P01', 'P01'])
    with pytest.raises(SessionError, match='repetitions'):
        new(tmp_path, repetitions=0)
    (tmp_path / 'session' / 'bags').mkdir(parents=True)   # a launched recorder's out_dir
    new(tmp_path)
    with pytest.raises(SessionError, match='not an empty folder'):
        new(tmp_path)
    with pytest.raises(SessionError, match='not a session folder'):
        Session.open(tmp_path)
    (tmp_path / 'session' / MANIFEST).write_text('{"schema": "x"}')
    with pytest.raises(SessionError, match='not a bip_ros.session/1 manifest'):
        Session.open(tmp_path / 'session')


def test_statuses_round_trip_and_atomic_save(tmp_path):
    s = new(tmp_path)
    d0, d1, d2 = s.demos[:3]
    s.begin(d0)
    s.set_bag(d0, fake_bag(s, 'demo_001'))
    s.finish(d0, 'passed')
    s.begin(d1)
    s.set_bag(d1, fake_bag(s, 'demo_002'))
    s.finish(d1, 'failed', ['/pam/state: missing (no pressures)'])
    s.skip(d2)
    again = Session.open(s.root)
    got = {d.id: (d.status, d.bag, d.checks) for d in again.demos[:3]}
    assert got == {d0.id: ('passed', 'bags/demo_001', []),
                   d1.id: ('failed', 'bags/demo_002', ['/pam/state: missing (no pressures)']),
                   d2.id: ('skipped', None, [])}
    assert again.counts()['pending'] == 9
    assert [p.name for p in s.root.iterdir() if p.name.endswith('.tmp')] == []
    with pytest.raises(SessionError, match='outside the session folder'):
        s.begin(s.demos[3])
        s.set_bag(s.demos[3], tmp_path)


def test_a_failed_save_keeps_the_previous_manifest(tmp_path, monkeypatch):
    s = new(tmp_path)
    before = (s.root / MANIFEST).read_bytes()

    def broken(*a, **k):
        raise OSError(28, 'No space left on device')
    monkeypatch.setattr(os, 'replace', broken)
    with pytest.raises(OSError):
        s.skip(s.demos[0])
    assert (s.root / MANIFEST).read_bytes() == before
    assert [p for p in s.root.iterdir() if p.name.endswith('.tmp')] == []


def test_resume_moves_the_interrupted_bag_aside_and_never_touches_finished_ones(tmp_path):
    s = new(tmp_path)
    done = []
    for k, d in enumerate(s.demos[:3]):
        s.begin(d)
        s.set_bag(d, fake_bag(s, f'demo_{k + 1:03d}'))
        s.finish(d, 'passed')
        done.append(s.bag_path(d))
    s.rerecord(s.demos[2])                  # its bag stays, as history
    hashes = [tree_hash(p) for p in done]
    killed = s.demos[3]
    s.begin(killed)
    s.set_bag(killed, fake_bag(s, 'demo_004'))
    stray = fake_bag(s, 'demo_005')          # opened by the recorder before the manifest said so
    # --- the collect process dies here; a new one opens the folder
    r = Session.open(s.root)
    notes = r.resume()
    assert any('interrupted during attempt 1' in n for n in notes)
    assert not (s.bags_dir / 'demo_004').exists() and not stray.exists()
    assert sorted(p.name for p in (s.root / 'aside').iterdir()) == [
        'demo_004.interrupted-1', 'demo_005.interrupted-1']
    assert [tree_hash(p) for p in done] == hashes
    k = r.get(killed.id)
    assert k.status == 'pending' and k.bag is None and r.data['active'] is None
    assert r.todo()[0].id == r.demos[2].id
    # a second interruption of the same name does not overwrite the first one set aside
    r.begin(k)
    r.set_bag(k, fake_bag(r, 'demo_004'))
    r2 = Session.open(s.root)
    r2.resume()
    assert (s.root / 'aside' / 'demo_004.interrupted-2').is_dir()
    assert [tree_hash(p) for p in done] == hashes
    assert r2.get(killed.id).attempts == 2
