# PAM driver (bip_ros.ros.nodes.pam_driver): per-muscle pressure PID (bip_ros.control.pid) behind
# the safety layer (PressureLimiter + SafetySupervisor, docs/SAFETY.md). Muscle set and
# per-muscle limits: config/muscles.yaml. Pressures gauge Pa, times s.
# Output: valve command = supply pressure the valve tries to reach, gauge Pa, <= max_pressure_pa.
# Gains tuned against config/plant.yaml (test/unit/test_sim_plant_pid.py checks a step settles).
# The defaults live in bip_ros/params/nodes/pam_driver.py; this file must equal them.
pam_driver:
  ros__parameters:
    backend: sim          # sim (/pam/valve_command + /pam/sensor) | internal | hardware
    valve_io_class: ""    # hardware: 'package.module:Class', a bip_ros.control.valve_io.ValveIO
    rate_hz: 500.0
    kp: 1.5
    ki: 20.0       # 1/s
    kd: 0.003      # s
    out_min: 0.0
    out_max: 700000.0
    i_limit: 300000.0
    kff: 1.0       # reference feedforward (the valve command is a pressure)
    state_rate_hz: 100.0            # /pam/state
    # safety (docs/SAFETY.md): time to safe <= reference_timeout_s + 2 ticks
    #   + max(ramp_time_s, max_i |max_i - rest_i| / max_rate_i)
    reference_timeout_s: 0.3        # 3 missed references at 10 Hz
    state_timeout_s: 0.1            # measured pressures stale after this (50 ticks; the sim
                                    # backend crosses DDS, which stalls ~0.1 s on a loaded PC)
    ramp_time_s: 1.0
    recover_hold_s: 0.5
    overpressure_margin_pa: 5000.0  # measured > max_pressure_pa + this (~6 sigma of the sensor
                                    # noise) for overpressure_samples samples: e-stop, vent
    overpressure_samples: 3
    device_timeout_s: 0.1           # ValveIO.set_command_timeout: the board goes safe by itself
    reference_resubscribe_s: 2.0    # active + reference stale this long + a publisher: resubscribe
    # plant-model check of the measurements (docs/SAFETY.md): spoofed/frozen sensor, stuck valve
    plant_check: auto               # auto: on for backends sim and internal | on | off
    plant_check_file: ""            # sim_plant params file with the model ("": config/plant.yaml)
    plant_check_margin_pa: 10000.0  # outside the model envelope by more (12.5 sigma): residual
    plant_check_samples: 10         # consecutive residuals of one muscle that trip
    plant_check_latency_s: 0.3      # DDS latency allowed on top of the dead time
    plant_check_frozen_samples: 25  # a bit-identical noisy reading this often: frozen (0: off)
    sensor_min_pa: -50000.0         # measurements outside are invalid (dropped)
    sensor_max_pa: 1000000.0
    # input guards
    reference_max_rate_hz: 30.0     # flood guard (10 Hz nominal)
    sensor_max_rate_hz: 1500.0      # flood guard (500 Hz nominal)
    max_future_s: 0.05
    reference_max_age_s: 0.5
    sensor_max_age_s: 0.2
    max_late_periods: 5.0           # loop later than this many periods: resync, count an overrun
    shutdown_timeout_s: 2.0         # longest ramp to safe on shutdown
    internal_seed: 0
    diagnostics_period_s: 1.0
