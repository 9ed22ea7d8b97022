"""The muscle set every muscle-driven node declares (read-only).

Their values are the robot description ``config/muscles.yaml`` (a data file, the one place
the robot's 27 muscles and their limits are written), passed to every node as ``/**``;
the specs therefore carry no default for them (``default=None``).
"""
from bip_ros.params.spec import MUSCLES, ParamSpec

__all__ = ['MUSCLE_PARAMS', 'MUSCLE_FIELDS']

MUSCLE_FIELDS = ('min_pressure_pa', 'max_pressure_pa', 'rest_pressure_pa', 'max_rate_pa_per_s')

MUSCLE_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('muscle_names', 'str[]', None, 'muscle names, the order of every per-muscle list',
              length=MUSCLES, read_only=True),
    ParamSpec('min_pressure_pa', 'float[]', None, 'lowest allowed pressure per muscle', 'Pa',
              length=MUSCLES, read_only=True),
    ParamSpec('max_pressure_pa', 'float[]', None, 'highest allowed pressure per muscle', 'Pa',
              length=MUSCLES, read_only=True),
    ParamSpec('rest_pressure_pa', 'float[]', None, 'safe (rest) pressure per muscle', 'Pa',
              length=MUSCLES, read_only=True),
    ParamSpec('max_rate_pa_per_s', 'float[]', None, 'pressure rate limit per muscle', 'Pa/s',
              lo=0.0, length=MUSCLES, read_only=True),
)
