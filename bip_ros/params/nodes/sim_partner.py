"""sim_partner: the simulated human partner in the graph.

The population settings (``rest_hand_xyz`` ... ``lead_goal_max_xyz``, plus ``rate_hz`` and
``dropout_probability``) are :class:`bip_ros.sim.partner.PartnerConfig`, which the
in-process simulator reads too (``PartnerConfig.load``). Positions in m in the robot base
frame (REP-103). Per-participant values are drawn uniformly from the ``*_range`` entries.

The population settings are fixed (the participants are drawn from them at start-up), except
``rate_hz`` (the timer is restarted) and ``dropout_probability`` (next repetition). Of the
node's own writable parameters, ``tracking_loss_at_s``, ``frame_id`` and ``repeat_after_s``
apply at once, the others (the participant, speed, seed, pause, start delay, goal, robot
seed) at the next repetition (``/sim_partner/restart``, or the next offer with
``repeat_after_s``).
"""
from bip_ros.params.nodes.muscles import MUSCLE_PARAMS
from bip_ros.params.spec import NodeSpec, ParamSpec as P

__all__ = ['MODES', 'SPEEDS', 'INTERACTIONS', 'CONFIG_FIELDS', 'SPEC']

MODES = ('lead', 'follow')
SPEEDS = ('fast', 'normal', 'slow', 'none')
#: the interactions the simulated partner performs (bip_ros.sim.repertoire), the default first
INTERACTIONS = ('handshake', 'fist_bump', 'high_five')

_CONFIG = (
    P('rate_hz', 'float', 30.0, 'hand sample rate', 'Hz', 1.0, 1000.0, dynamic=True),
    P('rest_hand_xyz', 'float[]', [0.85, -0.25, -0.35], "the human's right hand hanging, "
      'facing the robot', 'm', length=3, read_only=True),
    P('posture_offset_std_m', 'float', 0.03, "std of a participant's rest posture offset", 'm',
      0.0, read_only=True),
    P('normal_duration_range_s', 'float[]', [1.5, 2.5], "a participant's normal reach "
      'duration', 's', 0.0, length=2, read_only=True),
    P('speed_factor_range', 'float[]', [0.9, 1.1], "day-to-day variation of a participant's "
      'pace', '', 0.0, length=2, read_only=True),
    P('reaction_delay_range_s', 'float[]', [0.2, 0.4], 'after the go signal / the robot starts '
      'moving', 's', 0.0, length=2, read_only=True),
    P('speed_scale_fast', 'float', 0.6, 'reach duration scale of speed fast', '', 0.0,
      read_only=True),
    P('speed_scale_normal', 'float', 1.0, 'reach duration scale of speed normal', '', 0.0,
      read_only=True),
    P('speed_scale_slow', 'float', 1.6, 'reach duration scale of speed slow', '', 0.0,
      read_only=True),
    P('noise_std_range_m', 'float[]', [0.002, 0.004], 'hand tracking noise std (Kinect v2)',
      'm', 0.0, length=2, read_only=True),
    P('dropout_probability', 'float', 0.0, 'per-sample tracking dropout (lost samples are not '
      'published; next repetition)', '', 0.0, 1.0, dynamic=True),
    P('contact_offset_xyz', 'float[]', [0.04, 0.0, 0.0], 'human hand centre relative to the '
      'robot hand', 'm', length=3, read_only=True),
    P('anticipation_s', 'float', 0.3, 'follow mode: look-ahead on the robot hand', 's', 0.0,
      read_only=True),
    P('motion_threshold_m', 'float', 0.01, 'follow mode: robot motion the human reacts to',
      'm', 0.0, read_only=True),
    P('lead_goal_min_xyz', 'float[]', [0.36, -0.32, -0.25], 'lead mode: where participants '
      'shake hands (box corner)', 'm', length=3, read_only=True),
    P('lead_goal_max_xyz', 'float[]', [0.52, -0.12, -0.02], 'lead mode: where participants '
      'shake hands (box corner)', 'm', length=3, read_only=True),
)
#: the parameters that are PartnerConfig fields
CONFIG_FIELDS = tuple(p.name for p in _CONFIG)

SPEC = NodeSpec('sim_partner', MUSCLE_PARAMS + _CONFIG + (
    P('mode', 'str', 'lead', 'lead (own goal, BIP tests) or follow (the robot hand)',
      choices=MODES, read_only=True),
    P('speed', 'str', 'normal', 'reach speed; none: never moves (next repetition)',
      choices=SPEEDS, dynamic=True),
    P('interaction', 'str', 'handshake', 'which interaction the partner offers: its end-point '
      'box and contact offset (bip_ros.sim.repertoire; next repetition)',
      choices=INTERACTIONS, dynamic=True),
    P('interaction_sequence', 'str[]', [''], 'repetition k offers entry k (cyclic) instead of '
      'interaction (e.g. [fist_bump, handshake, high_five]); [\'\']: none (next repetition)',
      dynamic=True),
    P('participant_index', 'int', 0, 'which seeded participant (next repetition)', '', 0, 999,
      dynamic=True),
    P('seed', 'int', 0, 'seed of participants, goals and noise (next repetition)', '', 0,
      2**31 - 1, dynamic=True),
    P('pause_s', 'float', 0.0, 'extra pause before the reaction (next repetition)', 's', 0.0,
      60.0, dynamic=True),
    P('start_delay_s', 'float', 2.0, 'time from (re)start to the go signal (next repetition)',
      's', 0.0, 600.0, dynamic=True),
    P('tracking_loss_at_s', 'float', -1.0, 'simulate losing the person this long after the '
      'start (< 0: never)', 's', dynamic=True),
    P('goal_xyz', 'float[]', [0.0], 'lead-mode end point; [0.0]: seeded draw (next '
      'repetition)', 'm', dynamic=True),
    P('wait_for_restart', 'bool', False, 'hold the hand at rest until the first '
      '/sim_partner/restart', read_only=True),
    P('wait_for_bip', 'bool', False, 'hold the hand at rest until bip_node is active (the '
      'first bip/active message), then start_delay_s: no reach is missed at start-up',
      read_only=True),
    P('repeat_after_s', 'float', -1.0, 'offer the hand again (next repetition) this long '
      'after an interaction ends (bip/active true -> false); < 0: never', 's', -1.0, 600.0,
      dynamic=True),
    P('robot_seed', 'int', 0, 'seed of the robot hand model (next repetition)', '', 0,
      2**31 - 1, dynamic=True),
    P('frame_id', 'str', 'base_link', 'frame of the hand positions', dynamic=True),
    P('state_margin_pa', 'float', 50000.0, '/pam/state values further than this outside '
      '[min, max] are dropped', 'Pa', 0.0, read_only=True),
    P('state_max_rate_hz', 'float', 1000.0, 'flood guard on /pam/state', 'Hz', 1.0,
      read_only=True),
    P('scenario', 'str', '', 'JSON {"partner": partner_to_dict(...), "start_time": s}: an '
      'exact partner, applied when set; empty: none', dynamic=True),
    P('config_path', 'str', '', 'a sim_partner params file with the population settings; '
      'empty: the parameters above', read_only=True),
), summary='the simulated human: /human/right_hand at 30 Hz and /human/tracking')
