"""One way to build a BIP filter of either kind: the EKF (``BipFilter``) or eBIP.

Every caller (CLI, evaluation, closed-loop simulator, bip_node) asks :func:`make_filter` so a
``--filter`` option or a ``filter`` parameter is the only switch. Both kinds share the
interface ``reset / predict / update / assimilate / rollout / state_at_phase`` and the
properties ``phase, phase_velocity, phase_std, phase_velocity_std``.
"""
from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import fields
from typing import Union

from bip_ros.params import node_spec

from .ebip import EnsembleBipFilter, EnsembleConfig
from .filter import BipFilter
from .filter_config import FilterConfig
from .model import BipModel

__all__ = ['KINDS', 'AnyFilter', 'AnyConfig', 'MAX_UPDATE_INTERVAL_S', 'filter_config',
           'make_filter', 'filter_kind', 'update_interval', 'start_intervals']

#: the filter kinds, the first is the default (bip_node's ``filter`` choices)
KINDS: tuple[str, ...] = tuple(node_spec('bip_node')['filter'].choices)

AnyFilter = Union[BipFilter, EnsembleBipFilter]
AnyConfig = Union[FilterConfig, EnsembleConfig]

_CONFIGS = {'ekf': FilterConfig, 'ebip': EnsembleConfig}

#: the longest time one filter update may advance the phase: a gap in the hand stream
#: longer than this (a dropout, a stalled process) counts as this long, so the phase cannot
#: jump ahead of a partner the tracker lost (bip_node, the closed-loop simulator and the
#: recognition trials all step the filter through :func:`update_interval`)
MAX_UPDATE_INTERVAL_S = 0.5


def _check_kind(kind: str) -> str:
    if kind not in KINDS:
        raise ValueError(f'filter kind must be one of {", ".join(KINDS)}, got {kind!r}')
    return kind


def filter_config(kind: str = 'ekf', base: AnyConfig | None = None, **overrides) -> AnyConfig:
    """The config of ``kind``: the fields it shares with ``base`` (a config of either kind)
    carried over, then ``overrides`` (a key ``kind`` does not have is a ``ValueError``)."""
    cls = _CONFIGS[_check_kind(kind)]
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise ValueError(f'{kind} filter has no setting {", ".join(unknown)}')
    values = {}
    if base is not None:
        values = {f.name: getattr(base, f.name) for f in fields(base) if f.name in names}
    values.update(overrides)
    cfg = cls(**values)
    cfg.validate()
    return cfg


def make_filter(model: BipModel, kind: str = 'ekf', config: AnyConfig | None = None,
                **overrides) -> AnyFilter:
    """A fresh filter of ``kind`` ('ekf' or 'ebip') for ``model``.

    ``config`` may be a config of either kind (its shared fields are used); ``overrides`` set
    single fields, e.g. ``make_filter(model, 'ebip', ensemble_size=128, seed=3)``.
    """
    cfg = filter_config(kind, config, **overrides)
    return BipFilter(model, cfg) if kind == 'ekf' else EnsembleBipFilter(model, cfg)


def filter_kind(filt: AnyFilter) -> str:
    """The kind name of a filter object."""
    return 'ebip' if isinstance(filt, EnsembleBipFilter) else 'ekf'


def update_interval(dt: float | None) -> float:
    """The time one filter update advances: ``dt`` (the hand-stamp difference to the last
    assimilated sample; ``None`` or negative: 0) capped at :data:`MAX_UPDATE_INTERVAL_S`."""
    if dt is None:
        return 0.0
    return min(max(float(dt), 0.0), MAX_UPDATE_INTERVAL_S)


def start_intervals(samples: Iterable[tuple[float, object]], sample_rate_hz: float
                    ) -> Iterator[tuple[float, object, float]]:
    """``(stamp, y, dt)`` for the samples an interaction start hands over (its
    ``Event.samples``): the first advances one sample period, each later one its stamp
    difference through :func:`update_interval`. How every caller replays a start."""
    prev = None
    for stamp, y in samples:
        dt = 1.0 / sample_rate_hz if prev is None else update_interval(stamp - prev)
        prev = stamp
        yield stamp, y, dt
