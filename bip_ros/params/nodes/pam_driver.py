"""pam_driver: per-muscle pressure PID behind the safety layer (docs/SAFETY.md).

The PID gains and limits (``kp`` ... ``rate_hz``) are also what the in-process simulator uses
(``bip_ros.control.pid.PidGains.load``). Time to safe <= ``reference_timeout_s`` + 2 ticks
+ max(``ramp_time_s``, max_i |max_i - rest_i| / max_rate_i).
"""
from bip_ros.params.nodes.muscles import MUSCLE_PARAMS
from bip_ros.params.spec import NodeSpec, ParamSpec as P

__all__ = ['BACKENDS', 'SPEC']

BACKENDS = ('sim', 'internal', 'hardware')

SPEC = NodeSpec('pam_driver', MUSCLE_PARAMS + (
    P('backend', 'str', 'sim', 'sim: /pam/valve_command + /pam/sensor to sim_plant; internal: '
      'in-process simulated plant (LoopbackValveIO); hardware: valve_io_class',
      choices=BACKENDS, read_only=True),
    P('valve_io_class', 'str', '', "hardware backend: 'package.module:Class' (a "
      'bip_ros.control.valve_io.ValveIO)', read_only=True),
    P('rate_hz', 'float', 500.0, 'control loop rate', 'Hz', 10.0, 5000.0, read_only=True),
    P('kp', 'float', 1.5, 'proportional gain (valve Pa per Pa of error)', '', 0.0, 1e6,
      dynamic=True),
    P('ki', 'float', 20.0, 'integral gain', '1/s', 0.0, 1e6, dynamic=True),
    P('kd', 'float', 0.003, 'derivative gain on the measurement', 's', 0.0, 1e6, dynamic=True),
    P('out_min', 'float', 0.0, 'lowest valve command', 'Pa', read_only=True),
    P('out_max', 'float', 700000.0, 'highest valve command', 'Pa', read_only=True),
    P('i_limit', 'float', 300000.0, 'integral term bound', 'Pa', 0.0, read_only=True),
    P('kff', 'float', 1.0, 'reference feed-forward (1 for a pressure valve)', read_only=True),
    P('state_rate_hz', 'float', 100.0, '/pam/state rate', 'Hz', 1.0, 1000.0, read_only=True),
    P('reference_timeout_s', 'float', 0.3, 'reference stale after (3 missed references at '
      '10 Hz)', 's', 0.01, 10.0, dynamic=True),
    P('state_timeout_s', 'float', 0.1, 'measured pressures stale after (50 ticks; the sim '
      'backend crosses DDS, which stalls ~0.1 s on a loaded PC)', 's', 0.005, 10.0,
      dynamic=True),
    P('ramp_time_s', 'float', 1.0, 'ramp to safe pressure', 's', 0.01, 60.0, dynamic=True),
    P('recover_hold_s', 'float', 0.5, 'fault-free time before following again', 's', 0.0,
      60.0, dynamic=True),
    P('overpressure_margin_pa', 'float', 5000.0, 'measured > max_pressure_pa + this (about 6 '
      'sigma of the sensor noise) for overpressure_samples samples latches the e-stop and vents',
      'Pa', 0.0, 1e6, read_only=True),
    P('overpressure_samples', 'int', 3, 'consecutive measurements above the overpressure '
      'ceiling that trip (rides through single sensor spikes)', '', 1, 1000, read_only=True),
    P('device_timeout_s', 'float', 0.1, 'device-side command watchdog armed at configure '
      '(ValveIO.set_command_timeout): the board goes safe after this long without a valve '
      'command', 's', 0.005, 1.0, read_only=True),
    P('reference_resubscribe_s', 'float', 2.0, 'while active, a reference stale this long with a '
      'publisher on the topic: destroy and recreate the subscription (once per this period)',
      's', 0.1, 600.0, read_only=True),
    P('sensor_min_pa', 'float', -50000.0, 'measurements below are invalid (dropped)', 'Pa',
      read_only=True),
    P('sensor_max_pa', 'float', 1.0e6, 'measurements above are invalid (dropped)', 'Pa',
      read_only=True),
    P('reference_max_rate_hz', 'float', 30.0, 'flood guard on /pam/reference (10 Hz nominal)',
      'Hz', 0.1, 10000.0, read_only=True),
    P('sensor_max_rate_hz', 'float', 1500.0, 'flood guard on /pam/sensor (500 Hz nominal)',
      'Hz', 1.0, 100000.0, read_only=True),
    P('max_future_s', 'float', 0.05, 'accept stamps at most this far ahead', 's', 0.0, 10.0,
      read_only=True),
    P('reference_max_age_s', 'float', 0.5, 'drop references older than this', 's', 0.001,
      100.0, read_only=True),
    P('sensor_max_age_s', 'float', 0.2, 'drop /pam/sensor older than this', 's', 0.001, 100.0,
      read_only=True),
    P('max_late_periods', 'float', 5.0, 'loop later than this many periods: resync, count an '
      'overrun', '', 1.0, 1000.0, read_only=True),
    P('shutdown_timeout_s', 'float', 2.0, 'longest ramp to safe on shutdown', 's', 0.0, 60.0,
      read_only=True),
    P('publish_valve_command', 'bool', False, 'also publish /pam/valve_command with backend '
      'internal/hardware (always on for backend sim)', read_only=True),
    P('internal_seed', 'int', 0, 'seed of the internal plant', read_only=True),
    P('diagnostics_period_s', 'float', 1.0, '/diagnostics period', 's', 0.05, 60.0,
      read_only=True),
    P('autostart', 'bool', True, 'configure and activate at start (plain ros2 run, the launch '
      'file)', read_only=True),
    P('operator_token_path', 'str', '', "operator token file ('': "
      '$XDG_RUNTIME_DIR/bip_ros/operator_token, else /tmp/bip_ros-<uid>/operator_token); '
      'reset_estop and safety-parameter changes need a fresh one (bip-ros operator)',
      read_only=True),
    P('plant_check', 'str', 'auto', 'check the measured pressures against the plant model of '
      'plant_check_file (spoofed/frozen sensor, stuck valve, leak: e-stop, vent; docs/SAFETY.md); '
      'auto: on for backends sim and internal, off for hardware', choices=('auto', 'on', 'off'),
      read_only=True),
    P('plant_check_file', 'str', '', "sim_plant params file holding the plant model ('': the "
      'shipped config/plant.yaml)', read_only=True),
    P('plant_check_margin_pa', 'float', 10000.0, 'a measurement this far outside the model '
      'envelope is a residual (12.5 sigma of the sensor noise)', 'Pa', 0.0, 1e6, read_only=True),
    P('plant_check_samples', 'int', 10, 'consecutive residuals of one muscle that trip', '', 1,
      10000, read_only=True),
    P('plant_check_latency_s', 'float', 0.3, 'command + measurement latency the model allows on '
      'top of the dead time (sim: sim_plant max_age_s + sensor_max_age_s)', 's', 0.0, 5.0,
      read_only=True),
    P('plant_check_frozen_samples', 'int', 25, 'a noisy sensor repeating one value bit for bit '
      'this many times is frozen (0: off)', '', 0, 100000, read_only=True),
    P('configure_timeout_s', 'float', 10.0, 'configure waits this long for a valid pressure '
      'measurement (sim: the first /pam/sensor from sim_plant)', 's', 0.1, 600.0,
      read_only=True),
), summary='500 Hz per-muscle PID pressure control behind the safety layer')
