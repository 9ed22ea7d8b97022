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

__all__ = ['CSV_RATE_HZ', 'InputError', 'Demonstration', 'load_inputs', 'train_model',
           'progress']

CSV_RATE_HZ = 30.0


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


def _load_bag(path: Path, rate_hz: float, controlled_topic: str) -> Demonstration:
    from bip_ros.io.bags import load_demonstration
    data, names, info = load_demonstration(path, rate_hz=rate_hz,
                                           controlled_topic=controlled_topic)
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
