"""bip-ros collect's session loop (bip_ros.cli.collect_loop) against a fake graph link that
writes real bags: passed / failed / re-recorded / skipped / aborted demonstrations, the order of
the safety steps on an e-stop, the manifest after each, resume after an interruption."""
from __future__ import annotations

import io
import time

import numpy as np

from bip_ros.cli.collect_loop import Ui, record_one, run_session
from bip_ros.graph.collect_link import PlayerStatus
from bip_ros.io.bags import write_recording
from bip_ros.io.bags.check import CheckRules
from bip_ros.io.recording import Recording
from bip_ros.io.session import Session
from bip_ros.params import MuscleSet

MUSCLES = list(MuscleSet.load().names)


def recording(meta, muscles=MUSCLES, duration=3.0) -> Recording:
    rng = np.random.default_rng(0)
    h = np.arange(int(duration * 30)) / 30.0
    r = np.arange(int(duration * 10)) / 10.0
    s = np.arange(int(duration * 100)) / 100.0
    n = len(muscles)
    return Recording(h, rng.normal(0.3, 0.05, (len(h), 3)), r, rng.uniform(1e5, 3e5, (len(r), n)),
                     s, rng.uniform(1e5, 3e5, (len(s), n)), list(muscles), meta)


class FakeLink:
    """A graph that records a whole bag on play; ``bad`` trajectories lose a muscle once,
    ``estop`` trajectories latch the e-stop mid-play. ``log`` lists the calls in order."""

    def __init__(self, bags_dir, bad=(), estop=()):
        self.bags_dir, self.bad, self.estop = bags_dir, set(bad), set(estop)
        self.log, self.meta, self.n, self.status, self.problem = [], {}, 0, PlayerStatus(), None

    def prepare(self, participant, trajectory_id, repetition, speed=''):
        self.log.append(('prepare', trajectory_id))
        self.meta = {'participant': participant, 'trajectory_id': trajectory_id,
                     'repetition': str(repetition)}

    def start_recording(self):
        self.n += 1
        self.current = self.bags_dir / f'demo_{self.n:03d}'
        self.log.append(('start', self.current.name))
        return self.current

    def play(self):
        t = time.time()
        traj = self.meta['trajectory_id']
        self.log.append(('play', traj))
        if traj in self.estop:
            self.problem = 'driver estop: estop service'
            return t
        muscles = MUSCLES[:-1] if traj in self.bad else MUSCLES
        self.bad.discard(traj)
        write_recording(self.current, recording(self.meta, muscles))
        self.status = PlayerStatus('done', {'trajectory_id': traj, 'progress': '1.0'}, t + 0.01)
        return t

    def player_status(self):
        return self.status

    def driver_problem(self):
        return self.problem

    def cancel(self):
        self.log.append(('cancel', self.meta['trajectory_id']))
        self.status = PlayerStatus('cancelled', {'trajectory_id': self.meta['trajectory_id']},
                                   time.time() + 0.01)

    def stop_recording(self):
        self.log.append(('stop', self.current.name))
        if self.problem and not self.current.exists():
            write_recording(self.current, recording(self.meta, duration=0.5))


def session(tmp_path, trajectories=('T01', 'T02', 'T03'), **kw):
    return Session.create(tmp_path / 's', ['P01'], list(trajectories), seed=3, **kw)


def ui(headless=True, answers=(), retries=1):
    it = iter(answers)
    return Ui(headless, 0, retries, io.StringIO(), ask=lambda _p: next(it))


def test_headless_session_records_checks_and_rerecords(tmp_path):
    s = session(tmp_path)
    link = FakeLink(s.bags_dir, bad={'T02'})
    rc = run_session(s, link, ui(), CheckRules(), {}, 5.0, progress=False)
    assert rc == 0
    again = Session.open(s.root)
    assert [d.status for d in again.demos] == ['passed'] * 3
    t2 = next(d for d in again.demos if d.trajectory_id == 'T02')
    assert t2.attempts == 2 and len(t2.history) == 1
    assert t2.history[0]['status'] == 'failed'
    assert t2.history[0]['checks'][0].startswith('/pam/state: no pressure for 1 muscle(s)')
    assert (s.root / t2.history[0]['bag']).is_dir() and (s.root / t2.bag).is_dir()
    assert len({d.bag for d in again.demos}) == 3


def test_estop_cancels_the_player_before_stopping_and_marks_aborted(tmp_path):
    s = session(tmp_path)
    first = s.demos[0].trajectory_id
    link = FakeLink(s.bags_dir, estop={first})
    rc = run_session(s, link, ui(), CheckRules(), {}, 5.0, progress=False)
    assert rc == 3                                  # headless: an e-stop ends the session
    calls = [c for c, _ in link.log]
    assert calls == ['prepare', 'start', 'play', 'cancel', 'stop']
    d = Session.open(s.root).demos[0]
    assert d.status == 'aborted' and d.checks == ['driver estop: estop service']
    assert Session.open(s.root).data['active'] is None
    # the e-stop is still latched: the next attempt is refused before anything is recorded
    link.log.clear()
    out = record_one(s, s.demos[0], link, CheckRules(), 5.0)
    assert out.status == 'aborted' and [c for c, _ in link.log] == ['prepare']


def test_operator_choices_skip_rerecord_quit(tmp_path):
    s = session(tmp_path)
    link = FakeLink(s.bags_dir, bad={s.demos[1].trajectory_id})
    # demo 1: start, passes; demo 2: start, fails -> re-record, passes; demo 3: skip
    answers = ['', '', 'r', '', 's']   # a passed bag needs no answer
    rc = run_session(s, link, ui(False, answers), CheckRules(), {}, 5.0, progress=False)
    assert rc == 0
    assert [d.status for d in s.demos] == ['passed', 'passed', 'skipped']
    s2 = session(tmp_path / 'q')
    rc = run_session(s2, FakeLink(s2.bags_dir), ui(False, ['q']), CheckRules(), {}, 5.0,
                     progress=False)
    assert rc == 3 and s2.counts()['pending'] == 3


def test_a_killed_attempt_is_re_recorded_and_finished_bags_stay(tmp_path):
    s = session(tmp_path)
    link = FakeLink(s.bags_dir)
    record_one(s, s.demos[0], link, CheckRules(), 5.0)
    first = s.bag_path(s.demos[0])
    before = {p.name: p.read_bytes() for p in first.iterdir()}
    # the next attempt dies after the recorder started (collect SIGKILLed)
    s.begin(s.demos[1])
    link.prepare('P01', s.demos[1].trajectory_id, 1)
    s.set_bag(s.demos[1], link.start_recording())
    write_recording(link.current, recording(link.meta, duration=1.0))   # what the recorder left
    resumed = Session.open(s.root)
    resumed.resume()
    assert {p.name: p.read_bytes() for p in first.iterdir()} == before
    assert (s.root / 'aside' / 'demo_002.interrupted-1').is_dir()
    link.n = 1                       # the recorder's next free number is demo_002 again
    rc = run_session(resumed, link, ui(), CheckRules(), {}, 5.0, progress=False)
    assert rc == 0 and [d.status for d in resumed.demos] == ['passed'] * 3
    assert resumed.demos[1].bag == 'bags/demo_002' and resumed.demos[1].attempts == 2
    assert {p.name: p.read_bytes() for p in first.iterdir()} == before


# ------------------------------------------------------------------ the command line, no graph
def _cli(argv, capsys):
    from bip_ros.cli.main import main
    rc = main(argv)
    return rc, capsys.readouterr()


def test_collect_refuses_bad_input_in_one_line_and_creates_nothing(tmp_path, capsys):
    from bip_ros import paths
    lib = str(paths.config_path('trajectories/sim_training'))
    target = tmp_path / 'study'
    rc, cap = _cli(['collect', str(target), '--participants', 'P01,../x', '--library', lib,
                    '--headless'], capsys)
    assert rc == 2 and len(cap.err.strip().splitlines()) == 1
    assert "participant id '../x'" in cap.err and 'no path characters' in cap.err
    bad = tmp_path / 'bad.yaml'
    bad.write_text('format: bip_ros.trajectory_library\nversion: 1\ntrajectories: [{id: T1}]\n')
    rc, cap = _cli(['collect', str(target), '--participants', 'P01', '--library', str(bad)],
                   capsys)
    assert rc == 2 and len(cap.err.strip().splitlines()) == 1 and str(bad) in cap.err
    (tmp_path / 'notyaml.yaml').write_text('{{{')
    rc, cap = _cli(['collect', str(target), '--participants', 'P01', '--library',
                    str(tmp_path / 'notyaml.yaml')], capsys)
    assert rc == 2 and len(cap.err.strip().splitlines()) == 1
    rc, cap = _cli(['collect', str(target), '--participants', 'P01', '--library', lib,
                    '--trajectories', 'T01,T99'], capsys)
    assert rc == 2 and "unknown trajectory id 'T99'" in cap.err
    rc, cap = _cli(['collect', str(target)], capsys)
    assert rc == 2 and 'a new session needs --participants and --library' in cap.err
    assert not target.exists()


def test_train_on_a_session_uses_only_passed_demonstrations(tmp_path, capsys):
    s = Session.create(tmp_path / 's', ['P01', 'P02'], ['T01', 'T02', 'T03'], seed=1)
    link = FakeLink(s.bags_dir)
    for d in s.demos[:5]:
        record_one(s, d, link, CheckRules(), 5.0)
    s.finish(s.demos[1], 'failed', ['/pam/state: 50.0 Hz, expected 100 Hz'])
    s.skip(s.demos[5])
    out = tmp_path / 'm' / 'model.npz'
    out.parent.mkdir()
    rc, cap = _cli(['train', str(s.root), '--out', str(out), '--quiet', '--n-basis', '5'],
                   capsys)
    assert rc == 0, cap.err
    assert 'session ' in cap.out and '4 demonstration(s) used, 2 rejected' in cap.out
    assert f'rejected {s.demos[1].id}: failed: /pam/state: 50.0 Hz' in cap.out
    assert f'rejected {s.demos[5].id}: skipped' in cap.out
    assert 'participant P01: ' in cap.out and 'participant P02: ' in cap.out
    assert 'held-out controlled-DoF error n/a' not in cap.out
    assert (out.parent / 'model_demonstrations.png').is_file()
    from bip_ros.core.model import BipModel
    m = BipModel.load(out)
    assert m.n_demos == 4 and m.info['participants'] == ['P01', 'P02']


def test_a_recorder_refusing_to_start_aborts_before_anything_plays(tmp_path):
    from bip_ros.graph.errors import GraphError
    s = session(tmp_path)
    link = FakeLink(s.bags_dir)

    def full_disk():
        link.log.append(('start', None))
        raise GraphError('recorder refused to start: refused: /x: 10 bytes free < '
                         'min_free_bytes 67108864')
    link.start_recording = full_disk
    rc = run_session(s, link, ui(), CheckRules(), {}, 5.0, progress=False)
    # headless: tried once more (a fault may clear), then the session stops
    assert rc == 3 and [c for c, _ in link.log] == ['prepare', 'start'] * 2
    d = Session.open(s.root).demos[0]
    assert d.status == 'aborted' and d.bag is None and d.attempts == 2
    assert d.checks == ['recorder refused to start: refused: /x: 10 bytes free < '
                        'min_free_bytes 67108864']


def test_headless_re_records_after_a_driver_fault_that_clears(tmp_path):
    s = session(tmp_path)
    link = FakeLink(s.bags_dir)
    play = link.play

    def faulty_play():                      # the first play trips a fault that then clears
        t = play()
        if link.n == 1:
            link.problem = 'driver ramp_to_safe: measured pressures stale'
        return t

    def cancel():
        link.log.append(('cancel', link.meta['trajectory_id']))
        link.problem = None
        link.status = PlayerStatus('cancelled', {}, time.time() + 0.01)
    link.play, link.cancel = faulty_play, cancel
    link.status = PlayerStatus()
    rc = run_session(s, link, ui(), CheckRules(), {}, 5.0, progress=False)
    assert rc == 0 and [d.status for d in s.demos] == ['passed'] * 3
    assert s.demos[0].attempts == 2
    assert s.demos[0].history[0]['checks'] == ['driver ramp_to_safe: measured pressures stale']
