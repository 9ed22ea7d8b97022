# Per-muscle pressure PID of the PAM driver (bip_ros.control.pid.PidController).
# Output: valve command = supply pressure the valve tries to reach, gauge Pa.
# Gains tuned against config/plant.yaml (test/test_sim_pid.py checks a step settles).
pam_driver:
  ros__parameters:
    rate_hz: 500.0
    kp: 1.5
    ki: 20.0       # 1/s
    kd: 0.003      # s
    out_min: 0.0
    out_max: 700000.0
    i_limit: 300000.0
    kff: 1.0       # reference feedforward (the valve command is a pressure)
