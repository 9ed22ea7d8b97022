# tracker_bridge (bip_ros.ros.nodes.tracker_bridge): one tracker input -> /human/right_hand
# (PointStamped, metres, base_link, 30 Hz) and /human/tracking (Bool, latched).
tracker_bridge:
  ros__parameters:
    input: udp                  # point | pose | markers | udp
    input_topic: ""             # empty: /tracker/point, /tracker/pose, /body_tracking_data
    rate_hz: 30.0
    frame_id: base_link
    # static transform sensor -> robot: p = R(rpy) @ A(axes) @ p_sensor + translation
    axes: ["x", "y", "z"]       # e.g. ["z", "-x", "-y"] for an optical frame (x right, y down)
    rpy: [0.0, 0.0, 0.0]        # rad, fixed axes (roll about x, pitch about y, yaw about z)
    translation: [0.0, 0.0, 0.0]  # m, sensor origin in base_link
    # markers (Azure Kinect body tracking: marker id = body_id * 100 + joint)
    joint_index: 15             # K4ABT_JOINT_HAND_RIGHT
    body_selection: nearest     # nearest (to base_link origin) | first (lowest id) | id
    body_id: 0
    # udp (docs/TRACKER_UDP.md): ASCII "t x y z" or 32-byte little-endian <dddd
    udp_host: 127.0.0.1
    udp_port: 5005
    resample: hold              # hold | linear (interpolate, output lags by interp_delay_s)
    interp_delay_s: 0.034
    smoothing: none             # none | exponential | one_euro
    smoothing_tau_s: 0.05
    one_euro_min_cutoff: 1.0
    one_euro_beta: 0.5
    one_euro_d_cutoff: 1.0
    timeout_s: 0.3              # no valid sample this long: /human/tracking False
    max_distance_m: 3.0         # drop samples farther from the base
    max_input_rate_hz: 120.0    # flood guard (Kinect: 30 Hz)
    max_future_s: 0.1
    max_age_s: 0.5
    diagnostics_period_s: 1.0
