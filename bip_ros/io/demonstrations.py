"""Demonstration sets from disk: CSV files and rosbag2 (MCAP) bags as arrays in DoF order,
and a ``BipModel`` trained on them (what ``bip-ros train`` and ``bip-ros simulate --defaults``
share)."""
from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from bip_ros.paths import natural_key

__all__ = ['CSV_RATE_HZ', 'PRESSURE_MARGIN_PA', 'HAND_LIMIT_M', 'InputError', 'Demonstration',
           'check_physical', 'load_inputs', 'train_model', 'progress']

CSV_RATE_HZ = 30.0
#: a recorded pressure may lie this far outside a muscle's [min, max] (sensor noise,
#: overshoot; the driver's overpressure e-stop fires before max + this): beyond, it is not
#: a pressure this muscle set can have
PRESSURE_MARGIN_PA = 60000.0
#: a hand coordinate beyond this (m) is not a human hand next to the robot
HAND_LIMIT_M = 100.0


class InputError(ValueError):
    """Inputs that cannot be loaded or do not fit together."""


@dataclass
class Demonstration:
    """One input file or bag, as an array in DoF order."""

    source: str
    data: np.ndarray
    dof_names: list[str]
    units: list[str]
    observed_idx: np.ndarray
    rate_hz: float
    info: dict


def _csv_folder(path: Path) -> list[Path]:
    """CSV files directly in ``path`` (natural order), or [] if it holds none."""
    return sorted((p for p in path.glob('*.csv') if p.is_file()), key=natural_key)


def progress(items, desc: str, enabled: bool):
    """``items`` with a tqdm progress bar on stderr when ``enabled`` and there are several."""
    if not enabled or len(items) < 2:
        return items
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return items
    return tqdm(items, desc=desc, unit='input', file=sys.stderr, leave=False)


def _expand(inputs: Sequence[str]) -> list[tuple[str, Path]]:
    """``(kind, path)`` per CSV file or bag named by ``inputs`` (folders expanded)."""
    items: list[tuple[str, Path]] = []
    for raw in inputs:
        path = Path(raw)
        if not path.exists():
            raise InputError(f'{raw}: no such file or directory')
        if path.is_dir() and _csv_folder(path):
            items.extend(('csv', p) for p in _csv_folder(path))
        elif path.is_dir():
            from bip_ros.io.bags import find_bags
            items.extend(('bag', p) for p in find_bags(path))
        else:
            items.append(('csv', path))
    return items


def _load_csv(path: Path, observed_columns: str | None) -> Demonstration:
    from bip_ros.io.csv_data import load_csv, parse_columns
    data = load_csv(path)
    if observed_columns is None:
        raise InputError(f'{path}: CSV input needs --observed-columns A:B')
    obs = np.asarray(parse_columns(observed_columns, data.shape[1]), dtype=int)
    if obs.size == data.shape[1]:
        raise InputError(f'--observed-columns {observed_columns} leaves no controlled column '
                         f'in {path}')
    return Demonstration(str(path), data, [f'col{i}' for i in range(data.shape[1])],
                         [''] * data.shape[1], obs, CSV_RATE_HZ, {})


def check_physical(data: np.ndarray, names: Sequence[str], source: str,
                   controlled_topic: str, muscles=None,
                   observed_topic: str = '/human/right_hand') -> None:
    """Refuse (``InputError``, one line naming the bag, topic, DoF and value) a bag whose hand
    (first 3 columns, m) or pressures (the rest, Pa) lie outside what the muscle set can
    physically hold: non-finite, a hand coordinate beyond :data:`HAND_LIMIT_M`, a pressure
    outside the muscle's [min, max] widened by :data:`PRESSURE_MARGIN_PA` (a muscle the set
    does not name: the set's overall [min, max])."""
    if muscles is None:
        from bip_ros.params import MuscleSet
        muscles = MuscleSet.load()
    index = {n: i for i, n in enumerate(muscles.names)}
    glo, ghi = float(np.min(muscles.min_pa)), float(np.max(muscles.max_pa))
    for j, name in enumerate(names):
        col = data[:, j]
        if j < 3:
            topic, unit, lo, hi = observed_topic, 'm', -HAND_LIMIT_M, HAND_LIMIT_M
        else:
            i = index.get(name)
            lo, hi = (glo, ghi) if i is None else (float(muscles.min_pa[i]),
                                                   float(muscles.max_pa[i]))
            topic, unit = controlled_topic, 'Pa'
            lo, hi = lo - PRESSURE_MARGIN_PA, hi + PRESSURE_MARGIN_PA
        bad = np.flatnonzero(~np.isfinite(col) | (col < lo) | (col > hi))
        if bad.size:
            k = int(bad[np.argmax(np.abs(np.nan_to_num(col[bad], nan=np.inf)))])
            raise InputError(f'{source}: topic {topic}: {name} = {col[k]:.6g} {unit} at sample '
                             f'{k} is outside the physical range [{lo:.6g}, {hi:.6g}] {unit} '
                             f'({bad.size} samples)')


def _load_bag(path: Path, rate_hz: float, controlled_topic: str) -> Demonstration:
    from bip_ros.io.bags import load_demonstration
    data, names, info = load_demonstration(path, rate_hz=rate_hz,
                                           controlled_topic=controlled_topic)
    check_physical(data, names, str(path), controlled_topic)
    units = ['m'] * 3 + ['Pa'] * (len(names) - 3)
    return Demonstration(str(path), data, list(names), units, np.arange(3), rate_hz, dict(info))


def load_inputs(inputs: Sequence[str], observed_columns: str | None, rate_hz: float,
                controlled_topic: str = '/pam/state',
                show_progress: bool = False) -> list[Demonstration]:
    """CSV files (``observed_columns`` names the observed DoFs, a Python slice) and bag
    directories/folders (resampled at ``rate_hz``); all must have the same DoFs."""
    out = [_load_csv(path, observed_columns) if kind == 'csv'
           else _load_bag(path, rate_hz, controlled_topic)
           for kind, path in progress(_expand(inputs), 'loading', show_progress)]
    if not out:
        raise InputError('no inputs')
    first = out[0]
    for s in out[1:]:
        if s.dof_names != first.dof_names or not np.array_equal(s.observed_idx, first.observed_idx):
            raise InputError(f'{s.source}: {s.data.shape[1]} DoFs {s.dof_names[:4]}... do not '
                             f'match {first.source}')
    return out


def train_model(demos: list[Demonstration], n_basis: int = 15, width: float | None = None,
                scale: bool = True, shrinkage: float | None = None,
                noise_inflation: float | None = None, phase_accel_noise: float | None = None,
                show_progress: bool = False, log=None):
    """A ``BipModel`` trained on ``demos`` (all at one sample rate), its noise chosen by
    cross-validation across demonstrators (``bip_ros.core.tuning.train_tuned``):
    leave-one-participant-out when the inputs carry a ``participant`` (bag ``custom_data``),
    k-fold otherwise. ``noise_inflation`` / ``phase_accel_noise`` fix either instead."""
    from bip_ros.core.tuning import train_tuned
    first = demos[0]
    if len({s.rate_hz for s in demos}) != 1:
        raise InputError('inputs have different sample rates')
    parts = [s.info.get('participant') for s in demos]
    participants = parts if all(parts) else None
    return train_tuned([s.data for s in demos], first.observed_idx, participants=participants,
                       progress=show_progress, log=log, phase_accel_noise=phase_accel_noise,
                       dof_names=first.dof_names, units=first.units,
                       sample_rate_hz=first.rate_hz, n_basis=n_basis, width=width, scale=scale,
                       shrinkage=shrinkage, info={'sources': len(demos)},
                       **({} if noise_inflation is None
                          else {'noise_inflation': noise_inflation}))


LABEL_KEY = 'interaction'
"""The bag ``custom_data`` key that names a demonstration's interaction (its primitive)."""


def group_by_label(demos: list[Demonstration], key: str = LABEL_KEY
                   ) -> dict[str, list[Demonstration]]:
    """``demos`` grouped by their ``info[key]`` (first-seen order); every one needs a label."""
    groups: dict[str, list[Demonstration]] = {}
    for d in demos:
        label = d.info.get(key)
        if not label:
            raise InputError(f'{d.source}: no {key!r} label in its custom_data')
        groups.setdefault(str(label), []).append(d)
    return groups


def train_library(groups: dict[str, list[Demonstration]], log=None, **kwargs):
    """A ``PrimitiveLibrary``: one :func:`train_model` per label (its own prior and its own
    cross-validated noise), in the order of ``groups``; ``kwargs`` go to every training."""
    from bip_ros.core.library import PrimitiveLibrary
    if not groups:
        raise InputError('no labelled inputs')
    first = next(iter(groups.values()))[0]
    for label, demos in groups.items():
        for d in demos:
            if d.dof_names != first.dof_names or not np.array_equal(d.observed_idx,
                                                                    first.observed_idx):
                raise InputError(f'{d.source} ({label}): DoFs do not match {first.source}')
    models = {}
    for label, demos in groups.items():
        if log is not None:
            log(f'primitive {label}: {len(demos)} demonstrations')
        model = train_model(demos, log=log, **kwargs)
        model.info['interaction'] = label
        models[label] = model
    return PrimitiveLibrary.of(models)
