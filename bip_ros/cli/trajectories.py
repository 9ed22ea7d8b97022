"""``bip-ros trajectories``: build and check trajectory libraries (docs/INTERFACES.md).

- ``--from-end-points FILE --out LIBRARY.yaml``: one rest -> end trajectory per end posture
  of FILE, the shape of the simulator's training trajectories
  (:func:`bip_ros.io.trajectory_library.ramp`). An end posture is either ``pressures_pa``
  (muscle -> Pa; muscles not named keep their rest pressure: the real robot) or
  ``hand_xyz_m`` (a hand position, solved on the simulator's arm model with the seeded
  muscles of ``sim.protocol.end_pressures`` kept at rest).
- ``--check LIBRARY.yaml``: every problem, one line each, exit 2; or a summary, exit 0.

End-points file::

    format: bip_ros.end_points
    version: 1
    t_start_s: 1.0        # hold the start this long
    ramp_s: 3.0           # then ramp linearly to the end posture
    duration_s: 10.0      # and hold it until this time
    seed: 0               # hand_xyz_m only: which muscles stay at rest
    n_constant: 6
    end_points:
      - {id: T01, hand_xyz_m: [0.33, -0.30, -0.24]}
      - {id: X01, pressures_pa: {biceps_long: 300000.0}}
"""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

from bip_ros.cli.errors import CliError

__all__ = ['END_POINTS_FORMAT', 'add_parser', 'cmd_trajectories', 'library_from_file']

END_POINTS_FORMAT = 'bip_ros.end_points'
_SETTINGS = {'t_start_s': 1.0, 'ramp_s': 3.0, 'duration_s': 10.0, 'seed': 0, 'n_constant': 6}


def add_parser(sub) -> None:
    p = sub.add_parser('trajectories', help='build (from end postures) or check a trajectory '
                       'library', description=__doc__.splitlines()[0])
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument('--from-end-points', metavar='FILE', help='end-points file (YAML)')
    what.add_argument('--check', metavar='LIBRARY', help='check a library: one line per problem')
    p.add_argument('--out', metavar='LIBRARY', help='library to write (with --from-end-points)')
    p.add_argument('--force', action='store_true', help='overwrite --out if it exists')
    p.add_argument('--muscles', metavar='FILE', default=None,
                   help='muscle set (default: config/muscles.yaml of the package)')
    p.set_defaults(func=cmd_trajectories)


def _settings(doc: dict, path: Path) -> dict:
    out = dict(_SETTINGS)
    for key, default in _SETTINGS.items():
        if key in doc:
            value = doc[key]
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise CliError(f'{path}: {key} must be a number')
            out[key] = type(default)(value)
    return out


def _end_posture(entry: Any, k: int, muscles, path: Path) -> tuple[str, str, Any]:
    """(id, kind, value) of one end point: kind 'pressures' (n,) Pa or 'hand' (3,) m."""
    if not isinstance(entry, dict) or not isinstance(entry.get('id'), str):
        raise CliError(f'{path}: end point {k}: must be a mapping with an id')
    tid = entry['id']
    keys = {'hand_xyz_m', 'pressures_pa'} & set(entry)
    if len(keys) != 1 or set(entry) - {'id', 'description', 'hand_xyz_m', 'pressures_pa'}:
        raise CliError(f'{path}: end point {tid!r}: give exactly one of hand_xyz_m, '
                       'pressures_pa (and optionally description)')
    if 'hand_xyz_m' in entry:
        xyz = entry['hand_xyz_m']
        try:
            arr = np.asarray(xyz, float)
        except (TypeError, ValueError):
            arr = np.zeros(0)
        if arr.shape != (3,) or not np.all(np.isfinite(arr)):
            raise CliError(f'{path}: end point {tid!r}: hand_xyz_m must be 3 numbers (m)')
        return tid, 'hand', arr
    table = entry['pressures_pa']
    if not isinstance(table, dict):
        raise CliError(f'{path}: end point {tid!r}: pressures_pa must map muscles to Pa')
    end = np.asarray(muscles.rest_pa, float).copy()
    for name, value in table.items():
        if name not in muscles.names:
            raise CliError(f'{path}: end point {tid!r}, muscle {name!r}: not in the muscle set')
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise CliError(f'{path}: end point {tid!r}, muscle {name!r}: not a number (Pa)')
        end[muscles.names.index(name)] = float(value)
    return tid, 'pressures', end


def library_from_file(path: str | Path, muscles):
    """The library an end-points file describes (module doc); ``CliError``/``LibraryError``
    with one line on a bad file."""
    from bip_ros.io.trajectory_library import library_from_end_points, read_document
    path = Path(path)
    doc = read_document(path)
    if not isinstance(doc, dict) or doc.get('format') != END_POINTS_FORMAT \
            or doc.get('version') != 1:
        raise CliError(f'{path}: expected format {END_POINTS_FORMAT!r}, version 1')
    entries = doc.get('end_points')
    if not isinstance(entries, list) or not entries:
        raise CliError(f'{path}: end_points must be a non-empty list')
    s = _settings(doc, path)
    postures = [_end_posture(e, k, muscles, path) for k, e in enumerate(entries)]
    hands = [k for k, (_, kind, _) in enumerate(postures) if kind == 'hand']
    ends = {tid: value for tid, _, value in postures}
    descriptions = {e['id']: str(e['description']) for e in entries if e.get('description')}
    if hands:
        from bip_ros.sim.protocol import end_pressures
        from bip_ros.sim.robot import RobotModel
        robot = RobotModel(muscles, seed=s['seed'])
        # the index of each hand end point in the file seeds its resting muscles (as the
        # simulator's training trajectories do with their list index)
        for k in hands:
            tid, _, xyz = postures[k]
            ends[tid] = end_pressures(robot, xyz, s['seed'], s['n_constant'], first_index=k)[0]
            descriptions.setdefault(tid, 'rest -> hand at (' + ', '.join(
                f'{v:.3f}' for v in xyz) + ') m on the simulated arm')
    if len(ends) != len(postures):
        raise CliError(f'{path}: end point ids must be unique')
    return library_from_end_points(ends, muscles, t_start_s=s['t_start_s'], ramp_s=s['ramp_s'],
                                   duration_s=s['duration_s'], descriptions=descriptions)


def _muscles(args):
    from bip_ros.params import MuscleSet
    return MuscleSet.load(args.muscles)


def cmd_trajectories(args) -> int:
    from bip_ros.io.trajectory_library import check_document, read_document, save_library
    muscles = _muscles(args)
    if args.check:
        lib, problems = check_document(read_document(args.check), muscles, args.check)
        for line in problems:
            print(line, file=sys.stderr)
        if problems:
            return 2
        print(f'{args.check}: {len(lib)} trajectories OK ('
              + ', '.join(f'{t.id} {t.duration_s:g} s' for t in lib.trajectories) + ')')
        return 0
    if not args.out:
        raise CliError('--from-end-points needs --out LIBRARY.yaml')
    out = Path(args.out)
    if out.exists() and not args.force:
        raise CliError(f'{out} exists already (use --force to overwrite)')
    lib = library_from_file(args.from_end_points, muscles)
    header = (f'Trajectory library (docs/INTERFACES.md): {len(lib)} trajectories, '
              f'times s, pressures Pa.\nMade by: bip-ros trajectories --from-end-points '
              f'{Path(args.from_end_points).name}')
    save_library(lib, out, header)
    print(f'{out}: {len(lib)} trajectories ({", ".join(lib.ids)})')
    return 0
