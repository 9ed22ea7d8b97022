"""sim_plant: the simulated valves and muscles at 500 Hz.

The plant dynamics (``rate_hz`` ... ``seed``, :class:`bip_ros.params.plant.PlantParams`) are
shipped in ``config/plant.yaml`` together with the sources of their orders of magnitude; the
node's own settings in ``config/sim_plant.yaml``. Both files must equal these defaults
(test/unit/test_params.py).
"""
from bip_ros.params.nodes.muscles import MUSCLE_PARAMS
from bip_ros.params.spec import NodeSpec, ParamSpec as P

__all__ = ['INITIAL', 'PLANT_FIELDS', 'SPEC']

INITIAL = ('rest', 'zero', 'min')

_PLANT = (
    P('rate_hz', 'float', 500.0, 'plant step rate', 'Hz', 10.0, 5000.0, read_only=True),
    P('dead_time_s', 'float', 0.03, 'valve + tubing transport delay', 's', 0.0, 1.0,
      read_only=True),
    P('tau_pressure_pa', 'float[]', [100000.0, 600000.0], 'lag time constant breakpoints '
      '(interpolated, held constant outside; increasing)', 'Pa', read_only=True),
    P('tau_s', 'float[]', [0.045, 0.13], 'lag time constants at the breakpoints (> 0)', 's',
      0.0, read_only=True),
    P('max_fill_rate_pa_per_s', 'float', 4.0e6, 'choked inflow limit (> 0)', 'Pa/s', 0.0,
      read_only=True),
    P('max_exhaust_rate_pa_per_s', 'float', 3.0e6, 'choked outflow limit (> 0)', 'Pa/s', 0.0,
      read_only=True),
    P('hysteresis_pa', 'float', 2000.0, 'half-width of the play (backlash) operator', 'Pa',
      0.0, read_only=True),
    P('sensor_noise_std_pa', 'float', 800.0, 'pressure sensor noise (Gaussian) std', 'Pa', 0.0,
      read_only=True),
    P('supply_pressure_pa', 'float', 700000.0, 'supply pressure: the true pressure ceiling '
      '(> 0)', 'Pa', 0.0, read_only=True),
    P('seed', 'int', 0, 'noise seed', read_only=True),
)
#: the parameters that are plant dynamics (config/plant.yaml)
PLANT_FIELDS = tuple(p.name for p in _PLANT)

SPEC = NodeSpec('sim_plant', MUSCLE_PARAMS + _PLANT + (
    P('initial_pressure', 'str', 'rest', 'muscle pressures at start', choices=INITIAL,
      read_only=True),
    P('command_timeout_s', 'float', 0.1, 'device-side watchdog: no valid valve command this '
      'long (after the first) -> the valves vent to rest, reported in /diagnostics', 's', 0.001,
      1.0, dynamic=True),
    P('command_max_rate_hz', 'float', 1500.0, 'flood guard on /pam/valve_command (3x the '
      '500 Hz stream)', 'Hz', 1.0, 1e5, read_only=True),
    P('max_future_s', 'float', 0.05, 'drop commands stamped further ahead than this', 's', 0.0,
      10.0, read_only=True),
    P('max_age_s', 'float', 0.1, 'drop commands older than this', 's', 0.001, 100.0,
      read_only=True),
    P('diagnostics_period_s', 'float', 1.0, '/diagnostics period', 's', 0.05, 60.0,
      read_only=True),
), summary='simulated valves + McKibben muscles (PamPlant) at 500 Hz')
