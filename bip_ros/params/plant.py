"""The plant parameters: the one dataclass of the valve + muscle model's numbers.

These are the ``sim_plant`` node's plant parameters (``bip_ros.params.nodes.sim_plant``,
shipped in ``config/plant.yaml`` with their sources). Three users read them through
:meth:`PlantParams.load`: the simulator (:mod:`bip_ros.sim.plant`), the driver's plant-model
check (:mod:`bip_ros.control.plant_check`) and the reachable set (:mod:`bip_ros.core.feasible`).
SI units: Pa gauge, s.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from bip_ros.params.files import load_node
from bip_ros.params.loader import ConfigError

__all__ = ['PlantParams']


@dataclass(frozen=True)
class PlantParams:
    """Plant parameters (SI: Pa gauge, s); the model is described in :mod:`bip_ros.sim.plant`."""

    dead_time_s: float
    tau_pressure_pa: tuple[float, ...]
    tau_s: tuple[float, ...]
    max_fill_rate_pa_per_s: float
    max_exhaust_rate_pa_per_s: float
    hysteresis_pa: float
    sensor_noise_std_pa: float
    supply_pressure_pa: float
    rate_hz: float
    seed: int

    def __post_init__(self) -> None:
        if len(self.tau_pressure_pa) != len(self.tau_s) or len(self.tau_s) < 1:
            raise ConfigError('plant: tau_pressure_pa and tau_s must have equal, non-zero length')
        if np.any(np.diff(self.tau_pressure_pa) <= 0):
            raise ConfigError('plant: tau_pressure_pa must be increasing')
        if min(self.tau_s) <= 0:
            raise ConfigError('plant: tau_s must be > 0')
        for name in ('dead_time_s', 'hysteresis_pa', 'sensor_noise_std_pa'):
            if not np.isfinite(getattr(self, name)) or getattr(self, name) < 0:
                raise ConfigError(f'plant: field {name!r} must be finite and >= 0')
        for name in ('max_fill_rate_pa_per_s', 'max_exhaust_rate_pa_per_s',
                     'supply_pressure_pa', 'rate_hz'):
            if not getattr(self, name) > 0:
                raise ConfigError(f'plant: field {name!r} must be > 0')

    @classmethod
    def from_params(cls, params: dict[str, Any], **overrides) -> 'PlantParams':
        """The plant parameters among ``params`` (sim_plant names; others are ignored)."""
        kw = {f.name: params[f.name] for f in fields(cls) if f.name in params}
        kw.update(overrides)
        kw = {k: tuple(float(x) for x in v) if isinstance(v, (list, tuple)) else v
              for k, v in kw.items()}
        try:
            return cls(**kw)
        except TypeError as exc:
            raise ConfigError(f'plant: {exc}') from None

    @classmethod
    def load(cls, path: str | Path | None = None, **overrides) -> 'PlantParams':
        """The shipped plant parameters (or those of the ``sim_plant`` params file ``path``)."""
        try:
            return cls.from_params(load_node('sim_plant', path), **overrides)
        except ConfigError as exc:
            if path is None or str(exc).startswith(str(path)):
                raise
            raise ConfigError(f'{path}: {exc}') from None

    def tau(self, pressure_pa: np.ndarray) -> np.ndarray:
        """Lag time constant (s) at ``pressure_pa``, linear in between the breakpoints."""
        return np.interp(pressure_pa, self.tau_pressure_pa, self.tau_s)
