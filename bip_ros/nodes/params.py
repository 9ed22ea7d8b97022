"""Parameters shared by several nodes of the graph (muscle set, model path)."""
from __future__ import annotations

from rclpy.node import Node

from bip_ros.config import ConfigError, MuscleSet
from bip_ros.nodes.common import StartupError, declare

MUSCLE_FIELDS = ('muscle_names', 'min_pressure_pa', 'max_pressure_pa', 'rest_pressure_pa',
                 'max_rate_pa_per_s')


def declare_muscles(node: Node) -> MuscleSet:
    """Declare the muscle-set parameters (``config/muscles.yaml``, section ``/**``) read-only,
    defaulting to the package's file, and return the validated :class:`MuscleSet`."""
    try:
        default = MuscleSet.load()
    except (ConfigError, FileNotFoundError) as exc:
        raise StartupError(f'muscle set: {exc}') from None
    defaults = {
        'muscle_names': list(default.names),
        'min_pressure_pa': [float(v) for v in default.min_pa],
        'max_pressure_pa': [float(v) for v in default.max_pa],
        'rest_pressure_pa': [float(v) for v in default.rest_pa],
        'max_rate_pa_per_s': [float(v) for v in default.max_rate_pa_s],
    }
    desc = {
        'muscle_names': 'muscle names, in the order of every pressure vector',
        'min_pressure_pa': 'per-muscle minimum gauge pressure (Pa)',
        'max_pressure_pa': 'per-muscle maximum gauge pressure (Pa)',
        'rest_pressure_pa': 'per-muscle rest (safe) pressure (Pa)',
        'max_rate_pa_per_s': 'per-muscle pressure rate limit (Pa/s)',
    }
    values = {k: declare(node, k, defaults[k], desc[k], read_only=True) for k in MUSCLE_FIELDS}
    try:
        return MuscleSet.from_params(values, '<parameters>')
    except ConfigError as exc:
        raise StartupError(f'muscle set: {exc}') from None
