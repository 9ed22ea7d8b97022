# BIP filter node (bip_ros/ros/nodes/bip_node.py). Times in s, distances in m, rates in Hz.
# The defaults live in bip_ros/params/nodes/bip_node.py; this file must equal them (test/unit/
# test_params.py). Every parameter: docs/PARAMETERS.md.
bip_node:
  ros__parameters:
    model_path: ''               # empty: models/default_model.npz of the package
    autostart: true              # configure + activate at start (plain `ros2 run`)
    publish_rate_hz: 10.0        # /bip/trajectory rate (the paper: 3 Hz) ...
    publish_on_observation: false  # ... or after every hand observation (30 Hz)
    lookahead_s: 0.0             # trajectory starts this far ahead of the current phase
    feasible_trajectory: true    # project onto the reachable set (+ bip/trajectory_std)
    reference_anchor_tolerance_pa: 15000.0 # start from /pam/reference when the robot is this far off the previous trajectory; 0: off
    trajectory_dt: 0.1           # point spacing: the smoother samples it at 10 Hz
    max_trajectory_points: 100   # 10 s at 0.1 s; building 100 points costs ~0.4 ms
    start_threshold_m: 0.05      # hand displacement that starts an interaction
    pre_start_s: 1.0             # still-hand observations before the start fed to the filter
    tracking_timeout_s: 0.5      # no valid hand this long = tracking lost (15 samples at 30 Hz)
    end_phase: 0.97              # from this phase ...
    end_still_s: 3.0             # ... a hand still this long ends it: the robot holds the
                                 # handshake this long, then the smoother glides to rest
    still_radius_m: 0.02         # still = within this radius (tracking noise is ~3 mm)
    max_jump_m: 0.15             # a jump this large while idle is a new track
    max_future_s: 0.1            # stamp checks of /human/right_hand
    max_age_s: 0.5
    max_rate_hz: 300.0           # flood guard: 10x the 30 Hz tracker
    workspace_min_xyz: [-1.5, -1.5, -1.5]
    workspace_max_xyz: [2.5, 1.5, 1.5]
    frame_id: base_link
    # Filter noise: the model's, chosen by cross-validation at training (bip-ros train prints
    # the scores); -1 = the model's phase noise, scale 1 = the model's observation noise.
    phase_accel_noise: -1.0
    stillness_false_alarm: 0.001
    measurement_noise_scale: 1.0
