"""A demonstration-collection session on disk: a folder with the bags and a manifest.

::

    SESSION/
      manifest.json      participants, demonstrations (status, bag, checks), seed, files used
      library.yaml       a copy of the trajectory library played (sha256 in the manifest)
      config/            copies of the params files the graph ran with (sha256 each)
      bags/              the recorder's out_dir: one bag per recorded attempt
      aside/             partial bags of interrupted attempts, moved here, never reused

One demonstration per participant x trajectory x repetition. Participants keep the order given
(one sits for one block); within a participant, the (trajectory, repetition) order is a seeded
permutation, as a study would randomise it. Statuses: ``pending`` -> (``recorded`` ->)
``passed`` | ``failed``; ``skipped`` and ``aborted`` (e-stop or driver fault) by the operator or
the robot. The manifest is written atomically (temp file, fsync, ``os.replace``) after every
change, so a kill at any moment leaves the previous or the next manifest, never half of one.

Resume (:meth:`Session.resume`): the attempt that was running when the session stopped
(``active``), and any bag in ``bags/`` that no demonstration owns, is moved into ``aside/``
under a new name and its demonstration goes back to pending; a bag a demonstration owns is
never moved, renamed or rewritten. The schema is in docs/INTERFACES.md ("Session folder").
"""
from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import tempfile
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
from bip_ros.io.durable import fsync_dir

__all__ = ['SCHEMA', 'MANIFEST', 'STATUSES', 'FINAL', 'SessionError', 'Demonstration',
           'Session', 'validate_participant', 'is_session', 'sha256_file']

SCHEMA = 'bip_ros.session/1'
MANIFEST = 'manifest.json'
BAGS, ASIDE, CONFIG, LIBRARY = 'bags', 'aside', 'config', 'library.yaml'
STATUSES = ('pending', 'recorded', 'passed', 'failed', 'skipped', 'aborted')
#: statuses that end a demonstration (collect moves on)
FINAL = ('passed', 'failed', 'skipped')
_ID = re.compile(r'[A-Za-z0-9][A-Za-z0-9_.-]{0,63}')


class SessionError(ValueError):
    """A session folder or manifest that cannot be used, or a bad argument (one line)."""


def validate_participant(pid: str) -> str:
    """``pid`` if it is a usable participant id (it names bags and folders): 1-64 letters,
    digits, ``_ . -``, starting with a letter or digit. Raises :class:`SessionError`."""
    if not isinstance(pid, str) or not _ID.fullmatch(pid) or '..' in pid:
        raise SessionError(f'participant id {pid!r}: use 1-64 letters, digits, _ . - '
                           f'(starting with a letter or digit; no path characters)')
    return pid


def is_session(path) -> bool:
    """Whether ``path`` is a session folder (it holds a manifest)."""
    return (Path(path) / MANIFEST).is_file()


def sha256_file(path) -> str:
    h = hashlib.sha256()
    with open(path, 'rb') as fh:
        for block in iter(lambda: fh.read(1 << 20), b''):
            h.update(block)
    return h.hexdigest()


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec='seconds')


@dataclass
class Demonstration:
    """One participant x trajectory x repetition: its status, current bag (relative to the
    session), the check's problems, attempts made, and the bags of earlier attempts."""

    id: str
    participant: str
    trajectory_id: str
    repetition: int
    status: str = 'pending'
    bag: str | None = None
    checks: list[str] = field(default_factory=list)
    attempts: int = 0
    note: str = ''
    started: str | None = None
    finished: str | None = None
    history: list[dict] = field(default_factory=list)   # earlier attempts: bag, status, checks

    @classmethod
    def from_dict(cls, d: dict) -> 'Demonstration':
        try:
            demo = cls(**{k: d[k] for k in cls.__dataclass_fields__ if k in d})
        except TypeError as exc:
            raise SessionError(f'demonstration entry {d!r}: {exc}') from None
        if demo.status not in STATUSES:
            raise SessionError(f'demonstration {demo.id}: unknown status {demo.status!r}')
        return demo


def _plan(participants: Sequence[str], trajectories: Sequence[str], repetitions: int,
          seed: int) -> list[Demonstration]:
    rng = np.random.default_rng(int(seed))
    out = []
    for pid in participants:
        cells = [(t, r) for r in range(1, repetitions + 1) for t in trajectories]
        for k in rng.permutation(len(cells)):
            traj, rep = cells[int(k)]
            out.append(Demonstration(f'{pid}-{traj}-r{rep}', pid, traj, rep))
    return out


def _write_atomic(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f'.{path.name}.', suffix='.tmp', dir=path.parent)
    try:
        with os.fdopen(fd, 'w', encoding='utf8') as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    fsync_dir(path.parent)


class Session:
    """A session folder and its manifest (:meth:`create`, :meth:`open`); every change method
    saves the manifest atomically."""

    def __init__(self, root: Path, data: dict, demos: list[Demonstration]) -> None:
        self.root, self.data, self.demos = Path(root), data, demos

    # -- making and opening
    @classmethod
    def create(cls, root, participants: Sequence[str], trajectories: Sequence[str],
               repetitions: int = 1, seed: int = 0, library: Path | None = None,
               config_files: Iterable[Path] = (), extra: dict | None = None) -> 'Session':
        """A new session in ``root`` (absent or empty): the plan, a copy of ``library`` and of
        ``config_files``, their sha256. Raises :class:`SessionError` on bad arguments."""
        root = Path(root)
        empty_bags = (root / BAGS).is_dir() and not any((root / BAGS).iterdir())
        if root.exists() and (not root.is_dir() or any(
                p.name != BAGS or not empty_bags for p in root.iterdir())):
            raise SessionError(f'{root}: exists and is not an empty folder (resume a session '
                               f'with its folder holding {MANIFEST})')
        participants = [validate_participant(p) for p in participants]
        if not participants or len(set(participants)) != len(participants):
            raise SessionError(f'participants {participants}: give at least one, each once')
        if not trajectories or len(set(trajectories)) != len(trajectories):
            raise SessionError('trajectories: give at least one, each once')
        if int(repetitions) < 1:
            raise SessionError(f'repetitions must be >= 1, got {repetitions}')
        root.mkdir(parents=True, exist_ok=True)
        (root / BAGS).mkdir(exist_ok=True)   # a recorder may have made it (empty)
        files: dict[str, dict] = {}
        if library is not None:
            shutil.copyfile(library, root / LIBRARY)
            files['library'] = {'file': LIBRARY, 'source': str(library),
                                'sha256': sha256_file(root / LIBRARY)}
        config = {}
        for src in config_files:
            src = Path(src)
            (root / CONFIG).mkdir(exist_ok=True)
            shutil.copyfile(src, root / CONFIG / src.name)
            config[src.name] = {'file': f'{CONFIG}/{src.name}', 'source': str(src),
                                'sha256': sha256_file(src)}
        data = {'schema': SCHEMA, 'created': _now(), 'seed': int(seed),
                'repetitions': int(repetitions), 'participants': participants,
                'trajectories': list(trajectories), 'library': files.get('library'),
                'config': config, 'active': None, **(extra or {})}
        session = cls(root, data, _plan(participants, trajectories, int(repetitions), seed))
        session.save()
        return session

    @classmethod
    def open(cls, root) -> 'Session':
        """The session in ``root``. Raises :class:`SessionError` when it has no usable
        manifest."""
        root = Path(root)
        path = root / MANIFEST
        try:
            data = json.loads(path.read_text(encoding='utf8'))
        except FileNotFoundError:
            raise SessionError(f'{root}: not a session folder (no {MANIFEST})') from None
        except (OSError, ValueError) as exc:
            raise SessionError(f'{path}: unreadable manifest ({exc})') from None
        if not isinstance(data, dict) or data.get('schema') != SCHEMA:
            raise SessionError(f'{path}: not a {SCHEMA} manifest')
        demos = [Demonstration.from_dict(d) for d in data.pop('demonstrations', [])]
        for d in demos:
            validate_participant(d.participant)
        return cls(root, data, demos)

    def save(self) -> None:
        doc = {**self.data, 'updated': _now(), 'demonstrations': [asdict(d) for d in self.demos]}
        _write_atomic(self.root / MANIFEST, json.dumps(doc, indent=1) + '\n')

    # -- queries
    @property
    def bags_dir(self) -> Path:
        return self.root / BAGS

    @property
    def library_path(self) -> Path | None:
        lib = self.data.get('library')
        return self.root / lib['file'] if lib else None

    def get(self, demo_id: str) -> Demonstration:
        for d in self.demos:
            if d.id == demo_id:
                return d
        raise SessionError(f'{self.root}: no demonstration {demo_id!r}')

    def todo(self) -> list[Demonstration]:
        """Demonstrations still to record, in session order (pending, aborted)."""
        return [d for d in self.demos if d.status in ('pending', 'aborted')]

    def bag_path(self, demo: Demonstration) -> Path | None:
        return self.root / demo.bag if demo.bag else None

    def owned_bags(self) -> set[Path]:
        """Every bag a demonstration owns (current or earlier attempt): never touched again."""
        out = {self.root / d.bag for d in self.demos if d.bag and self.data['active'] != d.id}
        out |= {self.root / h['bag'] for d in self.demos for h in d.history if h.get('bag')}
        return out

    def counts(self) -> dict[str, int]:
        return {s: sum(d.status == s for d in self.demos) for s in STATUSES}

    # -- changes (each saves)
    def begin(self, demo: Demonstration) -> None:
        """``demo``'s attempt starts: it is the active one until :meth:`finish`."""
        if self.data.get('active'):
            raise SessionError(f'{self.root}: {self.data["active"]} is still active')
        if demo.status not in ('pending', 'aborted'):
            raise SessionError(f'demonstration {demo.id} is {demo.status}, not pending')
        if demo.bag:                  # an aborted attempt's bag stays, as history
            demo.history.append({'bag': demo.bag, 'status': demo.status, 'checks': demo.checks})
        demo.bag, demo.checks, demo.note = None, [], ''
        demo.status, demo.attempts, demo.started = 'pending', demo.attempts + 1, _now()
        self.data['active'] = demo.id
        self.save()

    def set_bag(self, demo: Demonstration, bag: Path) -> None:
        """The recorder opened ``bag`` (inside the session folder) for the active attempt."""
        bag = Path(bag).resolve()
        try:
            rel = bag.relative_to(self.root.resolve())
        except ValueError:
            raise SessionError(f'{bag}: the recorder writes outside the session folder '
                               f'{self.root} (start it with out_dir {self.bags_dir})') from None
        demo.bag = rel.as_posix()
        self.save()

    def finish(self, demo: Demonstration, status: str, checks: Sequence[str] = (),
               note: str = '') -> None:
        """The active attempt ended with ``status`` (recorded, passed, failed, aborted)."""
        if status not in STATUSES or status == 'pending':
            raise SessionError(f'finish: bad status {status!r}')
        demo.status, demo.checks, demo.note = status, list(checks), note
        demo.finished = _now()
        if self.data.get('active') == demo.id:
            self.data['active'] = None
        self.save()

    def skip(self, demo: Demonstration, note: str = 'skipped by the operator') -> None:
        demo.status, demo.note, demo.finished = 'skipped', note, _now()
        self.save()

    def rerecord(self, demo: Demonstration) -> None:
        """Back to pending for another attempt; the finished bag stays, as history."""
        if demo.bag:
            demo.history.append({'bag': demo.bag, 'status': demo.status, 'checks': demo.checks})
        demo.bag, demo.checks, demo.status = None, [], 'pending'
        self.save()

    def resume(self) -> list[str]:
        """Make an interrupted session consistent (see the module doc); what was done, one
        line each."""
        notes = []
        active = self.data.get('active')
        if active:
            demo = self.get(active)
            notes.append(f'{demo.id}: interrupted during attempt {demo.attempts}; re-recording')
            demo.bag, demo.checks, demo.status = None, [], 'pending'
            demo.note = 'interrupted'
            self.data['active'] = None
        owned = {p.resolve() for p in self.owned_bags()}
        if self.bags_dir.is_dir():
            for path in sorted(self.bags_dir.iterdir()):
                if path.name.startswith('.') or path.resolve() in owned:
                    continue
                moved = self._move_aside(path)
                notes.append(f'{path.name}: bag of an interrupted attempt moved to {moved}')
        self.save()
        return notes

    def _move_aside(self, path: Path) -> Path:
        aside = self.root / ASIDE
        aside.mkdir(exist_ok=True)
        k = 1
        while (aside / f'{path.name}.interrupted-{k}').exists():
            k += 1
        target = aside / f'{path.name}.interrupted-{k}'
        os.rename(path, target)
        return target.relative_to(self.root)
