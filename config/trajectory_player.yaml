# trajectory_player (bip_ros.ros.nodes.trajectory_player): plays one trajectory of a library
# as /pam/reference (lifecycle node; /trajectory_player/play and /trajectory_player/cancel,
# std_srvs/Trigger; status on /trajectory_player/status). Pressures Pa, times s.
trajectory_player:
  ros__parameters:
    library: ''                 # '' = config/trajectories/sim_training.yaml (the simulator's 12)
    trajectory_id: T01          # what the next play request plays (writable at run time)
    rate_hz: 10.0               # /pam/reference rate (the driver's nominal, as the smoother)
    glide_to_rest_s: 2.0        # glide to rest at least this long (never above the rate limit)
    max_rate_fraction: 1.0      # x max_rate_pa_per_s
    autostart: true             # configure and activate at start
    diagnostics_period_s: 1.0
