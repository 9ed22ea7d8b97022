"""One way to build a BIP filter of either kind: the EKF (``BipFilter``) or eBIP.

Every caller (CLI, evaluation, closed-loop simulator, bip_node) asks :func:`make_filter` so a
``--filter`` option or a ``filter`` parameter is the only switch. Both kinds share the
interface ``reset / predict / update / assimilate / rollout / state_at_phase`` and the
properties ``phase, phase_velocity, phase_std, phase_velocity_std``.
"""
from __future__ import annotations

from dataclasses import fields
from typing import Union

from bip_ros.params import node_spec

from .ebip import EnsembleBipFilter, EnsembleConfig
from .filter import BipFilter, FilterConfig
from .model import BipModel

__all__ = ['KINDS', 'AnyFilter', 'AnyConfig', 'filter_config', 'make_filter', 'filter_kind']

#: the filter kinds, the first is the default (bip_node's ``filter`` choices)
KINDS: tuple[str, ...] = tuple(node_spec('bip_node')['filter'].choices)

AnyFilter = Union[BipFilter, EnsembleBipFilter]
AnyConfig = Union[FilterConfig, EnsembleConfig]

_CONFIGS = {'ekf': FilterConfig, 'ebip': EnsembleConfig}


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
