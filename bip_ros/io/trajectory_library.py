"""The trajectory library: open-loop pressure trajectories the robot plays for demonstrations.

A library is a YAML file (schema in docs/INTERFACES.md, "Trajectory library"); SI units:
times in s, gauge pressures in Pa, muscle names those of ``config/muscles.yaml``::

    format: bip_ros.trajectory_library
    version: 1
    trajectories:
      - id: T01                          # letters, digits, '_', '-', '.'
        description: rest -> hand at (0.33, -0.30, -0.24) m
        times_s: [0.0, 1.0, 4.0, 10.0]   # sample times, first 0, strictly increasing
        pressures_pa:                    # one list per muscle, one value per sample
          trapezius_upper: [150000.0, 150000.0, 212345.6, 212345.6]
          ...

Between samples the reference is the linear interpolation; before the first and after the
last it holds. Every trajectory is checked on load against each muscle's [min, max] and its
rate limit (the change between two samples over their time difference); a problem raises
:class:`LibraryError` with one line naming the file, trajectory, muscle and sample.

:func:`ramp` is the shape of the simulator's open-loop training trajectories (rest -> end
pressures, linear over ``[t_start, t_start + ramp_s]``, held before and after); it lives here
so the simulator (``sim.protocol.OpenLoopPolicy``) and the library share one definition.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import yaml

from bip_ros.params import MuscleSet

__all__ = ['FORMAT', 'VERSION', 'LibraryError', 'Trajectory', 'TrajectoryLibrary', 'ramp',
           'ramp_trajectory', 'library_from_end_points', 'check_document', 'load_library',
           'save_library', 'library_document']

FORMAT = 'bip_ros.trajectory_library'
VERSION = 1
#: a trajectory id (it names bags and folders: no path characters)
ID_PATTERN = re.compile(r'^[A-Za-z0-9_.-]{1,64}$')
#: pressures are written rounded to this many decimals (0.1 Pa: far below any sensor)
DECIMALS = 1


class LibraryError(ValueError):
    """A trajectory library that cannot be used (one line: file, trajectory, muscle, sample)."""


def ramp(t: float, start: np.ndarray, end: np.ndarray, t_start: float,
         ramp_s: float) -> np.ndarray:
    """``start`` until ``t_start``, linear to ``end`` over ``ramp_s`` s, then ``end``."""
    s = np.clip((t - t_start) / ramp_s, 0.0, 1.0) if ramp_s > 0 else float(t >= t_start)
    return start + s * (end - start)


@dataclass(frozen=True)
class Trajectory:
    """One trajectory: sample times (k,) s and pressures (k, n_muscles) Pa, library order."""

    id: str
    times_s: np.ndarray
    pressures_pa: np.ndarray
    description: str = ''

    @property
    def duration_s(self) -> float:
        return float(self.times_s[-1])

    def at(self, t: float) -> np.ndarray:
        """Pressures (n,) at ``t`` s: linear between samples, held outside."""
        times, pos = self.times_s, self.pressures_pa
        if t <= times[0]:
            return pos[0].copy()
        if t >= times[-1]:
            return pos[-1].copy()
        k = int(np.searchsorted(times, t, side='right'))
        w = (t - times[k - 1]) / (times[k] - times[k - 1])
        return (1.0 - w) * pos[k - 1] + w * pos[k]


@dataclass(frozen=True)
class TrajectoryLibrary:
    """Trajectories over one muscle set (``muscle_names``, the order of every pressure row)."""

    muscle_names: tuple[str, ...]
    trajectories: tuple[Trajectory, ...]
    source: str = '<library>'
    comment: str = ''
    _by_id: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        self._by_id.update({t.id: t for t in self.trajectories})

    @property
    def ids(self) -> list[str]:
        return [t.id for t in self.trajectories]

    def __len__(self) -> int:
        return len(self.trajectories)

    def get(self, trajectory_id: str) -> Trajectory:
        """The trajectory ``trajectory_id``; ``LibraryError`` naming the known ids otherwise."""
        try:
            return self._by_id[trajectory_id]
        except KeyError:
            raise LibraryError(f'unknown trajectory id {trajectory_id!r} (known: '
                               f'{", ".join(self.ids)})') from None


# ------------------------------------------------------------------ checking a document
def _numbers(raw: Any) -> np.ndarray | None:
    """``raw`` as a 1-D float array, or None when it is not a list of numbers."""
    if not isinstance(raw, (list, tuple)) or any(isinstance(v, bool) for v in raw):
        return None
    try:
        arr = np.asarray(raw, dtype=float)
    except (TypeError, ValueError):
        return None
    return arr if arr.ndim == 1 else None


def _check_times(raw: Any, where: str) -> tuple[np.ndarray | None, list[str]]:
    times = _numbers(raw)
    if times is None or times.size == 0:
        return None, [f'{where}: times_s must be a non-empty list of numbers (s)']
    bad = np.flatnonzero(~np.isfinite(times))
    if bad.size:
        return None, [f'{where}, sample {int(bad[0])}: time is not a finite number']
    if times[0] != 0.0:
        return None, [f'{where}, sample 0: times_s must start at 0 (got {times[0]:g} s)']
    bad = np.flatnonzero(np.diff(times) <= 0)
    if bad.size:
        return None, [f'{where}, sample {int(bad[0]) + 1}: times_s must increase strictly']
    return times, []


def _check_muscle(name: str, raw: Any, times: np.ndarray, muscles: MuscleSet, j: int,
                  where: str) -> tuple[np.ndarray | None, list[str]]:
    """One muscle's samples against its limits and rate limit: (values or None, problems)."""
    at = f'{where}, muscle {name!r}'
    if not isinstance(raw, (list, tuple)):
        return None, [f'{at}: must be a list of numbers (Pa), one per sample']
    for i, v in enumerate(raw):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return None, [f'{at}, sample {i}: {v!r} is not a number (Pa)']
    vals = np.asarray(raw, dtype=float)
    if vals.size != times.size:
        return None, [f'{at}: {vals.size} samples, times_s has {times.size}']
    bad = np.flatnonzero(~np.isfinite(vals))
    if bad.size:
        return None, [f'{at}, sample {int(bad[0])}: not a finite number']
    lo, hi, rate = muscles.min_pa[j], muscles.max_pa[j], muscles.max_rate_pa_s[j]
    problems = []
    for i in np.flatnonzero((vals < lo) | (vals > hi))[:1]:
        limit = f'below min_pressure_pa {lo:g}' if vals[i] < lo else f'above max_pressure_pa {hi:g}'
        problems.append(f'{at}, sample {int(i)}: {vals[i]:g} Pa {limit} Pa')
    if times.size > 1:
        speed = np.abs(np.diff(vals)) / np.diff(times)
        for i in np.flatnonzero(speed > rate * (1.0 + 1e-9))[:1]:
            problems.append(f'{at}, sample {int(i) + 1}: {speed[i]:g} Pa/s from sample {int(i)} '
                            f'above max_rate_pa_per_s {rate:g} Pa/s')
    return (None if problems else vals), problems


def _check_trajectory(entry: Any, k: int, muscles: MuscleSet, source: str,
                      seen: set) -> tuple[Trajectory | None, list[str]]:
    if not isinstance(entry, dict):
        return None, [f'{source}: trajectory {k}: must be a mapping with id, times_s, '
                      'pressures_pa']
    tid = entry.get('id')
    if not isinstance(tid, str) or not ID_PATTERN.match(tid):
        return None, [f'{source}: trajectory {k}: id {tid!r} must be 1-64 letters, digits, '
                      "'_', '-' or '.'"]
    where = f'{source}: trajectory {tid!r}'
    if tid in seen:
        return None, [f'{where}: id used twice']
    seen.add(tid)
    unknown = sorted(set(entry) - {'id', 'description', 'times_s', 'pressures_pa'})
    if unknown:
        return None, [f'{where}: unknown key(s) {", ".join(unknown)}']
    times, problems = _check_times(entry.get('times_s'), where)
    if times is None:
        return None, problems
    table = entry.get('pressures_pa')
    if not isinstance(table, dict):
        return None, [f'{where}: pressures_pa must map muscle names to lists of Pa']
    for name in muscles.names:
        if name not in table:
            problems.append(f'{where}, muscle {name!r}: missing')
    for name in table:
        if name not in muscles.names:
            problems.append(f'{where}, muscle {name!r}: not in the muscle set')
    rows = []
    for j, name in enumerate(muscles.names):
        if name in table:
            vals, found = _check_muscle(name, table[name], times, muscles, j, where)
            problems += found
            rows.append(vals)
    if problems:
        return None, problems
    return Trajectory(tid, times, np.stack(rows, axis=1),
                      str(entry.get('description') or '')), []


def check_document(doc: Any, muscles: MuscleSet, source: str = '<library>',
                   ) -> tuple[TrajectoryLibrary | None, list[str]]:
    """A parsed library document checked in full: (library or None, every problem, one line
    each). The library is None when there is any problem."""
    if not isinstance(doc, dict):
        return None, [f'{source}: expected a mapping with format, version and trajectories']
    if doc.get('format') != FORMAT:
        return None, [f'{source}: format must be {FORMAT!r} (got {doc.get("format")!r})']
    if doc.get('version') != VERSION:
        return None, [f'{source}: version {doc.get("version")!r} not supported (this is '
                      f'version {VERSION})']
    entries = doc.get('trajectories')
    if not isinstance(entries, list) or not entries:
        return None, [f'{source}: trajectories must be a non-empty list']
    trajectories, problems, seen = [], [], set()
    for k, entry in enumerate(entries):
        traj, found = _check_trajectory(entry, k, muscles, source, seen)
        problems += found
        if traj is not None:
            trajectories.append(traj)
    if problems:
        return None, problems
    return TrajectoryLibrary(tuple(muscles.names), tuple(trajectories), source,
                             str(doc.get('comment') or '')), []


def read_document(path: str | Path) -> Any:
    """The parsed YAML of ``path``; ``LibraryError`` (one line) when unreadable or not YAML."""
    path = Path(path)
    try:
        return yaml.safe_load(path.read_text())
    except OSError as exc:
        raise LibraryError(f'{path}: cannot read trajectory library '
                           f'({exc.strerror or exc})') from None
    except yaml.YAMLError as exc:
        first = str(exc).splitlines()[0] if str(exc) else 'syntax error'
        raise LibraryError(f'{path}: not valid YAML ({first})') from None


def load_library(path: str | Path, muscles: MuscleSet) -> TrajectoryLibrary:
    """The library in ``path`` checked against ``muscles``; ``LibraryError`` with the first
    problem (one line naming the file, trajectory, muscle and sample) otherwise."""
    lib, problems = check_document(read_document(path), muscles, str(path))
    if problems:
        more = f' (+{len(problems) - 1} more problems)' if len(problems) > 1 else ''
        raise LibraryError(problems[0] + more)
    return lib


# ------------------------------------------------------------------ writing
def library_document(lib: TrajectoryLibrary) -> dict:
    """The YAML document of ``lib`` (pressures rounded to ``DECIMALS``)."""
    trajectories = []
    for t in lib.trajectories:
        entry: dict[str, Any] = {'id': t.id}
        if t.description:
            entry['description'] = t.description
        entry['times_s'] = [round(float(v), 6) for v in t.times_s]
        entry['pressures_pa'] = {name: [round(float(v), DECIMALS) for v in t.pressures_pa[:, j]]
                                 for j, name in enumerate(lib.muscle_names)}
        trajectories.append(entry)
    doc: dict[str, Any] = {'format': FORMAT, 'version': VERSION}
    if lib.comment:
        doc['comment'] = lib.comment
    doc['trajectories'] = trajectories
    return doc


def save_library(lib: TrajectoryLibrary, path: str | Path, header: str = '') -> Path:
    """Write ``lib`` to ``path`` (YAML, ``header`` as leading comment lines); returns it."""
    path = Path(path)
    text = ''.join(f'# {line}\n' if line else '#\n' for line in header.splitlines())
    text += yaml.safe_dump(library_document(lib), sort_keys=False, default_flow_style=None,
                           width=100)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


# ------------------------------------------------------------------ building from end points
def ramp_trajectory(trajectory_id: str, start: np.ndarray, end: np.ndarray,
                    t_start_s: float = 1.0, ramp_s: float = 3.0, duration_s: float = 10.0,
                    description: str = '') -> Trajectory:
    """The :func:`ramp` shape as library samples: hold ``start``, linear to ``end``, hold
    (the knots of the piecewise-linear shape, so ``at(t) == ramp(t, ...)`` exactly)."""
    if not (0.0 <= t_start_s and ramp_s > 0 and t_start_s + ramp_s <= duration_s):
        raise LibraryError(f'trajectory {trajectory_id!r}: need 0 <= t_start_s, ramp_s > 0 and '
                           f't_start_s + ramp_s <= duration_s (got {t_start_s:g}, {ramp_s:g}, '
                           f'{duration_s:g})')
    knots = [(0.0, start), (t_start_s, start), (t_start_s + ramp_s, end), (duration_s, end)]
    times, rows = [], []
    for t, p in knots:
        if not times or t > times[-1]:
            times.append(float(t))
            rows.append(np.asarray(p, float))
    return Trajectory(trajectory_id, np.asarray(times), np.stack(rows), description)


def library_from_end_points(end_points: Mapping[str, Sequence[float]], muscles: MuscleSet,
                            start: Sequence[float] | None = None, t_start_s: float = 1.0,
                            ramp_s: float = 3.0, duration_s: float = 10.0,
                            descriptions: Mapping[str, str] | None = None,
                            comment: str = '') -> TrajectoryLibrary:
    """One :func:`ramp_trajectory` per end posture: ``end_points`` maps a trajectory id to
    its end pressures (n_muscles,) Pa, muscle order; every trajectory starts at ``start``
    (default: the rest pressures). The result is checked like a loaded library
    (``LibraryError`` on a limit or rate problem)."""
    p0 = np.asarray(muscles.rest_pa if start is None else start, float)
    descriptions = descriptions or {}
    trajectories = []
    for tid, end in end_points.items():
        end = np.asarray(end, float)
        if end.shape != (muscles.n,):
            raise LibraryError(f'trajectory {tid!r}: end posture has {end.size} values, '
                               f'expected {muscles.n} (one per muscle)')
        trajectories.append(ramp_trajectory(tid, p0, end, t_start_s, ramp_s, duration_s,
                                            descriptions.get(tid, '')))
    lib = TrajectoryLibrary(tuple(muscles.names), tuple(trajectories), comment=comment)
    checked, problems = check_document(library_document(lib), muscles)
    if problems:
        raise LibraryError(problems[0])
    return checked
