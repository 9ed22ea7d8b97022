"""tracker_bridge: one hand tracker input -> /human/right_hand and /human/tracking."""
from bip_ros.params.spec import NodeSpec, ParamSpec as P

__all__ = ['INPUTS', 'SMOOTHING', 'BODY', 'RESAMPLE', 'SPEC']

INPUTS = ('point', 'pose', 'markers', 'udp')
SMOOTHING = ('none', 'exponential', 'one_euro')
BODY = ('nearest', 'first', 'id')
RESAMPLE = ('hold', 'linear')

SPEC = NodeSpec('tracker_bridge', (
    P('input', 'str', 'udp', 'which tracker input', choices=INPUTS, read_only=True),
    P('input_topic', 'str', '', "input topic (empty: the input's default: /tracker/point, "
      '/tracker/pose, /body_tracking_data)', read_only=True),
    P('rate_hz', 'float', 30.0, 'output rate', 'Hz', 1.0, 1000.0, read_only=True),
    P('frame_id', 'str', 'base_link', 'output frame', read_only=True),
    P('input_frame_id', 'str', '', 'point/pose/markers: the sensor frame the static transform '
      'is for; inputs in another (non-empty) frame are dropped; empty: any', read_only=True),
    P('translation', 'float[]', [0.0, 0.0, 0.0], 'sensor frame origin in the robot frame', 'm',
      length=3, read_only=True),
    P('rpy', 'float[]', [0.0, 0.0, 0.0], 'sensor frame roll, pitch, yaw (fixed axes)', 'rad',
      length=3, read_only=True),
    P('axes', 'str[]', ['x', 'y', 'z'], 'input axis (optionally -) that becomes x, y, z '
      'before the rotation, e.g. [z, -x, -y] for an optical frame', length=3, read_only=True),
    P('joint_index', 'int', 15, 'markers: k4abt joint index (15 = HAND_RIGHT); marker id = '
      'body_id * 100 + joint', '', 0, 99, read_only=True),
    P('body_selection', 'str', 'nearest', 'markers: nearest (to the base), first (lowest id) or '
      'id (body_id)', choices=BODY, dynamic=True),
    P('body_id', 'int', 0, 'markers: body id for body_selection id', '', 0, 2**31 - 1,
      dynamic=True),
    P('udp_host', 'str', '127.0.0.1', 'udp: address to bind (docs/TRACKER_UDP.md)',
      read_only=True),
    P('udp_port', 'int', 5005, 'udp: port to bind (0 = any free port)', '', 0, 65535,
      read_only=True),
    P('resample', 'str', 'hold', 'hold the newest sample or interpolate linearly (output lags '
      'by interp_delay_s)', choices=RESAMPLE, read_only=True),
    P('interp_delay_s', 'float', 0.034, 'linear: output lags the newest sample by this', 's',
      0.0, 1.0, read_only=True),
    P('smoothing', 'str', 'none', 'smoothing of the transformed samples', choices=SMOOTHING,
      read_only=True),
    P('smoothing_tau_s', 'float', 0.05, 'exponential: time constant', 's', 0.0, 10.0,
      read_only=True),
    P('one_euro_min_cutoff', 'float', 1.0, 'one_euro: min cutoff', 'Hz', 1e-3, 1000.0,
      read_only=True),
    P('one_euro_beta', 'float', 0.5, 'one_euro: speed coefficient', 's/m', 0.0, 1000.0,
      read_only=True),
    P('one_euro_d_cutoff', 'float', 1.0, 'one_euro: speed cutoff', 'Hz', 1e-3, 1000.0,
      read_only=True),
    P('timeout_s', 'float', 0.3, 'no valid sample for this long: tracking lost', 's', 0.01,
      60.0, dynamic=True),
    P('max_distance_m', 'float', 3.0, 'drop samples farther from the base', 'm', 0.01, 100.0,
      dynamic=True),
    P('max_input_rate_hz', 'float', 120.0, 'flood guard on the input (Kinect: 30 Hz)', 'Hz',
      1.0, 1e5, read_only=True),
    P('max_future_s', 'float', 0.1, 'accept stamps this far ahead', 's', 0.0, 10.0,
      read_only=True),
    P('max_age_s', 'float', 0.5, 'drop samples older than this', 's', 0.001, 100.0,
      read_only=True),
    P('diagnostics_period_s', 'float', 1.0, '/diagnostics period', 's', 0.05, 60.0,
      read_only=True),
), summary='one hand tracker input -> /human/right_hand (base_link, 30 Hz) + /human/tracking')
