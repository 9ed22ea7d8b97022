"""The operator's session loop of ``bip-ros collect``, ROS-free: for each demonstration still
to do, prompt (or not, headless), start the recorder with the demonstration's metadata, play
the trajectory, stop when it ends (the player's glide to rest is not recorded), check the bag,
then re-record / skip / quit.

The graph is reached through a *link* (:class:`bip_ros.graph.collect_link.GraphLink` on the
running graph; a fake in the unit tests) with ``prepare``, ``start_recording``, ``play``,
``player_status``, ``driver_problem``, ``cancel`` and ``stop_recording``. An e-stop or driver
fault, a player fault, a timeout or Ctrl-C aborts the demonstration: the player is cancelled
first (the robot glides to rest), then the recorder stopped, and the demonstration marked
``aborted`` with the reason.
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from typing import Callable, TextIO

from bip_ros.io.bags.check import CheckRules, check_bag
from bip_ros.io.session import Demonstration, Session, SessionError

__all__ = ['Outcome', 'Ui', 'record_one', 'run_session']

#: player states that end a play
PLAYER_END = ('done', 'cancelled', 'fault')


@dataclass
class Outcome:
    """How one attempt ended: its status (passed, failed, aborted) and the reasons."""

    status: str
    problems: list[str] = field(default_factory=list)


class Ui:
    """The operator's terminal: prompts, countdown and choices; ``headless`` answers every
    prompt itself (start at once; re-record a failed bag up to ``retries`` times, then move on;
    re-record after a driver fault up to ``retries`` times, then quit; quit after an e-stop,
    which needs a person)."""

    def __init__(self, headless: bool, countdown_s: int = 3, retries: int = 1,
                 out: TextIO | None = None, ask: Callable[[str], str] = input) -> None:
        self.headless, self.countdown_s, self.retries = headless, int(countdown_s), int(retries)
        self.out, self.ask = out or sys.stdout, ask

    def say(self, text: str) -> None:
        print(text, file=self.out, flush=True)

    def announce(self, demo: Demonstration, k: int, n: int, duration_s: float | None) -> str:
        """Tell the operator what comes next; 'go', 'skip' or 'quit'."""
        dur = f', {duration_s:.1f} s' if duration_s else ''
        self.say(f'[{k}/{n}] participant {demo.participant}: trajectory {demo.trajectory_id} '
                 f'(repetition {demo.repetition}{dur}, attempt {demo.attempts + 1})')
        if self.headless:
            return 'go'
        self.say('  the robot will play the trajectory; the participant shakes its hand as it '
                 'comes. Keep the e-stop in reach.')
        answer = self.ask('  Enter: start, s: skip, q: quit > ').strip().lower()
        return {'s': 'skip', 'q': 'quit'}.get(answer[:1], 'go')

    def countdown(self) -> None:
        if self.headless:
            return
        for k in range(self.countdown_s, 0, -1):
            self.say(f'  {k} ...')
            time.sleep(1.0)
        self.say('  go')

    def after(self, demo: Demonstration, outcome: Outcome) -> str:
        """'next', 'rerecord', 'skip' or 'quit' after an attempt."""
        for line in outcome.problems:
            self.say(f'  {outcome.status}: {line}')
        if outcome.status == 'passed':
            self.say('  bag passed the checks')
            return 'next'
        if self.headless:
            if outcome.status == 'aborted' and (_estop(outcome) or demo.attempts > self.retries):
                return 'quit'
            return 'rerecord' if demo.attempts <= self.retries else 'next'
        answer = self.ask('  r: re-record, s: skip, q: quit, Enter: keep and go on > ')
        return {'r': 'rerecord', 's': 'skip', 'q': 'quit'}.get(answer.strip().lower()[:1],
                                                                'next')


def _estop(outcome: Outcome) -> bool:
    """Whether the abort was the latched e-stop (it needs a person to release it)."""
    return any(p.startswith('driver estop') for p in outcome.problems)


def _wait_driver_ok(link, timeout_s: float) -> str | None:
    """None once the driver can carry a demonstration, else its problem after ``timeout_s``
    (at once for a latched e-stop). A fault clears by itself once its cause is gone."""
    deadline = time.monotonic() + timeout_s
    while True:
        problem = link.driver_problem()
        if problem is None or problem.startswith('driver estop') or \
                time.monotonic() >= deadline:
            return problem
        time.sleep(0.1)


def _line(exc: BaseException) -> str:
    return ' '.join(str(exc).split()) or type(exc).__name__


def _wait_played(link, trajectory_id: str, t_play: float, timeout_s: float,
                 tick: Callable[[float], None]) -> Outcome | None:
    """Wait for the player to end this play; None when done, else the abort's Outcome."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        problem = link.driver_problem()
        if problem:
            return Outcome('aborted', [problem])
        st = link.player_status()
        if st.rx >= t_play and st.values.get('trajectory_id', trajectory_id) == trajectory_id:
            tick(st.progress)
            if st.message in ('gliding', 'done'):     # the trajectory is over
                return None
            if st.message in ('cancelled', 'fault'):
                why = st.values.get('reason') or st.values.get('fault') or ''
                return Outcome('aborted', [f'player {st.message}' + (f': {why}' if why else '')])
        time.sleep(0.05)
    return Outcome('aborted', [f'player did not finish within {timeout_s:.0f} s'])


def _wait_at_rest(link, since: float, timeout_s: float = 30.0) -> None:
    """Wait for the player to end its glide to rest (the next play is refused until then)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        st = link.player_status()
        if st.rx >= since and st.message in ('done', 'idle', 'cancelled', 'fault'):
            return
        time.sleep(0.05)


def record_one(session: Session, demo: Demonstration, link, rules: CheckRules,
               timeout_s: float, tick: Callable[[float], None] = lambda _p: None,
               ready_s: float = 20.0) -> Outcome:
    """One attempt of ``demo``: begin, wait up to ``ready_s`` for the driver to be ok, record,
    play, stop, check; the manifest follows each step. Anything that goes wrong after the
    recorder started aborts (player cancelled first)."""
    session.begin(demo)
    try:
        link.prepare(demo.participant, demo.trajectory_id, demo.repetition)
        problem = _wait_driver_ok(link, ready_s)
        bag = None if problem else link.start_recording()
    except (ValueError, OSError, RuntimeError) as exc:   # GraphError: nothing recorded
        problem = _line(exc)
    if not problem:
        try:
            session.set_bag(demo, bag)
        except SessionError as exc:
            link.stop_recording()
            problem = _line(exc)
    if problem:
        session.finish(demo, 'aborted', [problem])
        return Outcome('aborted', [problem])
    outcome: Outcome | None
    t_play = time.time()
    try:
        t_play = link.play()
        outcome = _wait_played(link, demo.trajectory_id, t_play, timeout_s, tick)
    except KeyboardInterrupt:
        outcome = Outcome('aborted', ['interrupted by the operator (Ctrl-C)'])
    except Exception as exc:  # noqa: BLE001 - the robot is made safe before anything else
        outcome = Outcome('aborted', [_line(exc)])
    since = t_play
    if outcome is not None:
        since = time.time()
        link.cancel()
    link.stop_recording()
    _wait_at_rest(link, since)
    if outcome is None:
        res = check_bag(session.bag_path(demo), rules)
        outcome = Outcome('passed' if res.passed else 'failed', res.problems)
    session.finish(demo, outcome.status, outcome.problems)
    return outcome


def _bar(session: Session, enabled: bool):
    total = len(session.demos)
    done = total - len(session.todo())
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return None
    return tqdm(total=total, initial=done, desc='session', unit='demo', file=sys.stderr,
                disable=not enabled, leave=True)


def run_session(session: Session, link, ui: Ui, rules: CheckRules,
                durations: dict[str, float], margin_s: float = 30.0,
                progress: bool = True) -> int:
    """Record every demonstration still to do; 0 when the session is complete, 3 when it
    stopped early (quit or abort: resume later with the same folder)."""
    bar = _bar(session, progress)
    try:
        while session.todo():
            demo = session.todo()[0]
            k = session.demos.index(demo) + 1
            choice = ui.announce(demo, k, len(session.demos), durations.get(demo.trajectory_id))
            if choice == 'quit':
                return 3
            if choice == 'skip':
                session.skip(demo)
                bar and bar.update(1)
                continue
            ui.countdown()
            timeout = durations.get(demo.trajectory_id, 60.0) + margin_s
            outcome = record_one(session, demo, link, rules, timeout)
            choice = ui.after(demo, outcome)
            if choice == 'rerecord':
                session.rerecord(demo)
                continue
            if choice == 'skip':
                session.skip(demo, f'skipped after {outcome.status}')
            if choice == 'quit':
                return 3
            if demo.status in ('passed', 'failed', 'skipped'):
                bar and bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    c = session.counts()
    ui.say(f'session complete: {c["passed"]} passed, {c["failed"]} failed, {c["skipped"]} '
           f'skipped of {len(session.demos)} -> {session.root}')
    return 0
