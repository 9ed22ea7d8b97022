"""smoother: /bip/trajectory -> alpha-beta smoothed, rate-limited /pam/reference."""
from bip_ros.params.nodes.muscles import MUSCLE_PARAMS
from bip_ros.params.spec import NodeSpec, ParamSpec as P

__all__ = ['SPEC']

SPEC = NodeSpec('smoother', MUSCLE_PARAMS + (
    P('rate_hz', 'float', 10.0, '/pam/reference rate', 'Hz', 0.5, 1000.0, read_only=True),
    # alpha/beta: the paper's 0.5 / 0.1 smooth the jumps between successive trajectories and
    # lag the chain by ~40 ms; with feasible trajectories (bip_node) there are no jumps, and
    # 0.9 / 0.2 take the prediction-vs-measured RMSE down by a further third (bench/lag.py)
    P('alpha', 'float', 0.9, 'alpha-beta smoother alpha, (0, 1] (the paper: 0.5)', '', 1e-6,
      1.0, dynamic=True),
    P('beta', 'float', 0.2, 'alpha-beta smoother beta, [0, 4 - 2 alpha) (the paper: 0.1)', '',
      0.0, 4.0, dynamic=True),
    P('max_rate_fraction', 'float', 0.5, 'rate limit as a fraction of max_rate_pa_per_s (< 1 '
      "keeps the driver's limiter idle)", '', 1e-3, 1.0, read_only=True),
    P('compensate_lag', 'bool', True, "sample each muscle's trajectory ahead by its identified "
      'dead time + lag (bip_ros.core.leadlag), so the measured pressure meets the prediction '
      'on time', dynamic=True),
    P('tick_on_trajectory', 'bool', True, 'turn each new trajectory into a reference at once '
      'and phase-lock the tick to the re-plans (else a fixed-rate timer: a re-plan reaches the '
      'reference up to one period late)', read_only=True),
    P('lag_model_path', 'str', '', 'model file whose control_lag is used (bip-ros '
      'identify-lag); empty: the default model; without one: identified on the plant model',
      read_only=True),
    P('trajectory_timeout_s', 'float', 1.0, 'no new trajectory for this long: glide to rest',
      's', 0.01, 60.0, dynamic=True),
    P('require_tracking', 'bool', True, 'glide to rest until /human/tracking is True',
      dynamic=True),
    P('max_future_s', 'float', 0.2, 'drop trajectories stamped further ahead than this', 's',
      0.0, 10.0, read_only=True),
    P('trajectory_max_age_s', 'float', 1.0, 'drop trajectories older than this', 's', 0.01,
      100.0, read_only=True),
    P('range_tolerance_pa', 'float', 50000.0, 'drop trajectories this far outside [min, max] '
      '(closer ones are clamped)', 'Pa', 0.0, 1e7, read_only=True),
    P('trajectory_max_rate_hz', 'float', 60.0, 'flood guard on /bip/trajectory', 'Hz', 0.1,
      1e4, read_only=True),
    P('max_points', 'int', 10000, 'drop longer trajectories', '', 1, 1000000, read_only=True),
    P('diagnostics_period_s', 'float', 1.0, '/diagnostics period', 's', 0.05, 60.0,
      read_only=True),
), summary='/bip/trajectory -> smooth, rate-limited /pam/reference at 10 Hz')
