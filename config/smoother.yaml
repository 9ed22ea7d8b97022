# smoother (bip_ros.ros.nodes.smoother): /bip/trajectory -> /pam/reference (alpha-beta smoothed,
# rate-limited, clamped to config/muscles.yaml). Glides to rest when /bip/active or
# /human/tracking is False, or the trajectory is stale. Pressures Pa, times s.
smoother:
  ros__parameters:
    rate_hz: 10.0
    alpha: 0.9                  # AlphaBetaSmoother, (0, 1]; the paper: 0.5
    beta: 0.2                   # [0, 4 - 2 alpha); the paper: 0.1
    max_rate_fraction: 0.5      # x max_rate_pa_per_s; < 1 keeps the driver's limiter idle
    compensate_lag: true        # sample ahead by the identified dead time + lag per muscle
    tick_on_trajectory: true    # reference at once on a new trajectory, tick phase-locked to it
    lag_model_path: ''          # its control_lag; empty: the default model (else the plant's)
    trajectory_timeout_s: 1.0   # no new trajectory for this long: glide to rest
    require_tracking: true      # rest until /human/tracking is True
    max_future_s: 0.2           # drop trajectories stamped further ahead
    trajectory_max_age_s: 1.0   # drop trajectories older than this
    range_tolerance_pa: 50000.0 # drop points this far outside [min, max]; closer are clamped
    trajectory_max_rate_hz: 60.0
    max_points: 10000
    diagnostics_period_s: 1.0
