# Simulated human partner (bip_ros.sim.partner). Positions in m in the robot base frame
# (REP-103), times in s. Per-participant values are drawn uniformly from the *_range entries
# (make_participants); the remaining values are shared. The node's other parameters
# (mode, speed, seed, ...): docs/PARAMETERS.md; defaults in bip_ros/params/nodes/sim_partner.py.
sim_partner:
  ros__parameters:
    rate_hz: 30.0
    rest_hand_xyz: [0.85, -0.25, -0.35]     # human's right hand hanging, facing the robot
    posture_offset_std_m: 0.03
    normal_duration_range_s: [1.5, 2.5]     # a participant's normal reach duration
    speed_factor_range: [0.9, 1.1]          # day-to-day variation of a participant's pace
    reaction_delay_range_s: [0.2, 0.4]      # after the go signal / the robot starts moving
    speed_scale_fast: 0.6
    speed_scale_normal: 1.0
    speed_scale_slow: 1.6
    noise_std_range_m: [0.002, 0.004]       # Kinect v2 hand tracking noise
    dropout_probability: 0.0                # per sample; tracking losses
    contact_offset_xyz: [0.04, 0.0, 0.0]    # human hand centre relative to the robot hand
    anticipation_s: 0.3                     # follow mode: look-ahead on the robot hand
    motion_threshold_m: 0.01                # follow mode: robot motion the human reacts to
    lead_goal_min_xyz: [0.36, -0.32, -0.25] # lead mode: where participants shake hands
    lead_goal_max_xyz: [0.52, -0.12, -0.02]
