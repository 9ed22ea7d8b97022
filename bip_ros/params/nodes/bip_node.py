"""bip_node: the BIP filter in the graph (lifecycle node).

Every writable parameter takes effect at once (the filter noise from the next observation
on, the input checks for the next message); ``model_path`` and ``autostart`` are fixed.
``phase_accel_noise`` is also the closed-loop simulator's value (``bip_ros.sim.closed_loop``),
so ``bip-ros report`` and the graph run the same filter. Both noise parameters default to the
model's values (chosen at training by cross-validation, ``bip_ros.core.tuning``); set them
only to override.
"""
from bip_ros.params.nodes.muscles import MUSCLE_PARAMS
from bip_ros.params.spec import NodeSpec, ParamSpec as P

__all__ = ['SPEC', 'FILTERS']

#: the filter kinds (``bip_ros.core.filters.KINDS`` reads them here), the first the default
FILTERS = ('ekf', 'ebip')

SPEC = NodeSpec('bip_node', MUSCLE_PARAMS + (
    P('model_path', 'str', '', 'BIP model file (npz); empty: models/default_model.npz of the '
      'package', read_only=True),
    P('autostart', 'bool', True, 'configure and activate at start (plain ros2 run)',
      read_only=True),
    P('publish_rate_hz', 'float', 10.0, '/bip/trajectory rate (the paper: 3 Hz; 10 Hz halves the '
      'prediction-vs-measured RMSE, bench/lag.py)', 'Hz', 0.1, 100.0, dynamic=True),
    P('publish_on_observation', 'bool', False, 'publish /bip/trajectory after every hand '
      'observation (30 Hz) instead', dynamic=True),
    P('lookahead_s', 'float', 0.0, 'trajectory starts this far ahead of the current phase',
      's', 0.0, 2.0, dynamic=True),
    P('feasible_trajectory', 'bool', True, 'project every trajectory onto the reachable set '
      '(muscle limits, plant slew and smoother rate limit) from the previous one at its stamp; '
      'std of the prediction incl. the clipped part on bip/trajectory_std '
      '(bip_ros.core.feasible)', dynamic=True),
    P('reference_anchor_tolerance_pa', 'float', 15000.0, 'a trajectory starts from '
      '/pam/reference instead of the previous trajectory when that is this far off where the '
      'previous trajectory puts the robot (a glide to rest); 0: off (bip_ros.core.shaping)',
      'Pa', 0.0, 1e7, read_only=True),
    P('trajectory_dt', 'float', 0.1, 'time between trajectory points (the smoother samples '
      'it at 10 Hz)', 's', 0.01, 1.0, dynamic=True),
    P('max_trajectory_points', 'int', 100, 'cap on the points of one trajectory (10 s at '
      '0.1 s; building 100 points costs ~0.4 ms)', '', 2, 2000, dynamic=True),
    P('start_threshold_m', 'float', 0.05, 'hand displacement that starts an interaction', 'm',
      0.001, 1.0, dynamic=True),
    P('pre_start_s', 'float', 1.0, 'still-hand observations before the start fed to the '
      'filter', 's', 0.0, 5.0, dynamic=True),
    P('tracking_timeout_s', 'float', 0.5, 'no valid hand for this long = tracking lost (15 '
      'samples at 30 Hz)', 's', 0.05, 10.0, dynamic=True),
    P('end_phase', 'float', 0.97, 'phase from which a still hand ends the interaction', '',
      0.5, 1.0, dynamic=True),
    P('end_still_s', 'float', 3.0, 'a hand still this long after end_phase ends the '
      'interaction: the robot holds the handshake this long, then the smoother glides to '
      'rest', 's', 0.0, 30.0, dynamic=True),
    P('still_radius_m', 'float', 0.02, 'a hand within this radius counts as still (tracking '
      'noise is ~3 mm)', 'm', 0.001, 0.5, dynamic=True),
    P('max_jump_m', 'float', 0.15, 'a jump this large between samples while idle is a new '
      'track', 'm', 0.01, 5.0, dynamic=True),
    P('max_duration_s', 'float', 60.0, 'longest interaction; 0: no limit', 's', 0.0, 3600.0,
      dynamic=True),
    P('stall_timeout_s', 'float', 10.0, 'an interaction whose phase advanced less than '
      'stall_min_progress this long ends (it never hangs at one phase); 0: off', 's', 0.0,
      3600.0, dynamic=True),
    P('stall_min_progress', 'float', 0.01, 'phase progress that counts for stall_timeout_s', '',
      0.0, 1.0, dynamic=True),
    P('max_future_s', 'float', 0.1, 'hand stamps further ahead of the clock are dropped', 's',
      0.0, 10.0, dynamic=True),
    P('max_age_s', 'float', 0.5, 'hand stamps older than this are dropped', 's', 0.01, 60.0,
      dynamic=True),
    P('max_rate_hz', 'float', 300.0, 'flood guard: hand messages per second accepted at most '
      '(10x the 30 Hz tracker)', 'Hz', 1.0, 10000.0, dynamic=True),
    P('workspace_min_xyz', 'float[]', [-1.5, -1.5, -1.5], 'hand positions below this corner '
      'are dropped', 'm', -100.0, 100.0, length=3, dynamic=True),
    P('workspace_max_xyz', 'float[]', [2.5, 1.5, 1.5], 'hand positions above this corner are '
      'dropped', 'm', -100.0, 100.0, length=3, dynamic=True),
    P('frame_id', 'str', 'base_link', 'expected hand frame (empty frame ids are accepted)',
      dynamic=True),
    P('phase_accel_noise', 'float', -1.0, 'filter phase-acceleration noise; negative: the '
      "model's (chosen by cross-validation at training; 1e-3 for an untuned model)", '1/s^3',
      -1.0, 10.0, dynamic=True),
    P('stillness_false_alarm', 'float', 1e-3, 'probability per observation that the still-hand '
      'test (chi-square on the demonstrations\' fit residual) takes a still hand for a moving '
      'one. The phase is held until the hand has moved, the wait then aligned with the '
      "demonstrations' rest before their reach; once the hand rests after the reach the "
      "phase ends no later than the demonstrations' mean duration after the onset; a hand "
      "that stops in the reach from the filter's pace, where the demonstrations' does not "
      '(nor where this reach ends), holds the phase until it moves again '
      '(bip_ros.core.stillness, bip_ros.core.pause). 0: the constant-velocity model '
      'everywhere', '', 0.0, 0.5,
      read_only=True),
    P('measurement_noise_scale', 'float', 1.0, "scales the model's observation noise (1: the "
      "model's, chosen by cross-validation at training)", '', 1e-6, 1e6, dynamic=True),
    P('filter', 'str', 'ekf', 'filter kind: ekf (structured EKF) or ebip (ensemble BIP, '
      'bip_ros.core.ebip)', choices=FILTERS, read_only=True),
    P('ensemble_size', 'int', 256, 'eBIP members (filter: ebip; 256 costs '
      '< 1 ms per update + trajectory, bench/filter_speed.py)', '', 2, 100000, read_only=True),
    P('seed', 'int', 0, 'eBIP random seed: the same seed replays identically (filter: ebip)',
      '', 0, 2 ** 31 - 1, read_only=True),
    P('commit_probability', 'float', 0.999, 'a model with several primitives: commit to one '
      'when its probability reaches this (bip_ros.core.recognition); the robot holds rest '
      'until then', '', 0.51, 1.0, read_only=True),
    P('recognition_forgetting', 'float', 1.0, 'forgetting factor of the primitive '
      'probabilities of the filter evidence (unused by the default reach evidence; '
      'bench/recognition.py)', '', 0.01, 1.0,
      read_only=True),
    P('recognition_std_m', 'float', 0.01, 'observation noise of the recognition likelihoods '
      '(bip_ros.core.reach), common to every primitive', 'm', 1e-4, 1.0, read_only=True),
), summary='BIP filter: hand observations -> phase and predicted muscle pressures',
    lifecycle=True)
