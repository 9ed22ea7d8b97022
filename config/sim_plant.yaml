# sim_plant node settings. The plant dynamics (dead time, lag, flow limits, noise) are in
# config/plant.yaml (same node section); pass that file too, or -p name:=value. Muscle set:
# config/muscles.yaml. Defaults: bip_ros/params/nodes/sim_plant.py (this file must equal them).
sim_plant:
  ros__parameters:
    initial_pressure: rest      # rest | zero | min: muscle pressures at start
    command_timeout_s: 0.1      # no valid valve command this long: vent to rest (reported)
    command_max_rate_hz: 1500.0 # flood guard on /pam/valve_command (3x the 500 Hz stream)
    max_future_s: 0.05          # drop commands stamped further ahead than this, s
    max_age_s: 0.1              # drop commands older than this, s
    diagnostics_period_s: 1.0
