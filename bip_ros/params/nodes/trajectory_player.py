"""trajectory_player: plays one trajectory of a library as /pam/reference (lifecycle node).

``library`` is read when the node is configured (a bad file: configure fails with one line);
``trajectory_id`` names what the next ``/trajectory_player/play`` plays and may change at
run time; the others are fixed. The rate limit is the muscles' ``max_rate_pa_per_s`` times
``max_rate_fraction``; ``glide_to_rest_s`` is how long the glide to rest takes at least (the
rate limit may make it longer, never shorter). ``rate_hz`` is 10 Hz like the smoother's, the rate the
driver's reference contract is made for (``reference_timeout_s`` 0.3 s = 3 missed references,
flood guard 30 Hz): the driver rate-limits and tracks at its own 500 Hz, so a faster reference
adds load, not smoothness.
"""
from bip_ros.params.nodes.muscles import MUSCLE_PARAMS
from bip_ros.params.spec import NodeSpec, ParamSpec as P

__all__ = ['SPEC']

SPEC = NodeSpec('trajectory_player', MUSCLE_PARAMS + (
    P('library', 'str', '', "trajectory library (YAML, docs/INTERFACES.md); '': the shipped "
      "example config/trajectories/sim_training.yaml (the simulator's 12)", read_only=True),
    P('trajectory_id', 'str', 'T01', 'the trajectory the next play request plays',
      dynamic=True),
    P('rate_hz', 'float', 10.0, "/pam/reference rate: the driver's nominal reference rate "
      "(the smoother's; its flood guard reference_max_rate_hz stays above it)", 'Hz', 1.0,
      1000.0, read_only=True),
    P('glide_to_rest_s', 'float', 2.0, 'glide to rest after the trajectory or on cancel, at '
      'least this long (never faster than the rate limit)', 's', 0.0, 60.0, read_only=True),
    P('max_rate_fraction', 'float', 1.0, 'rate limit as a fraction of max_rate_pa_per_s', '',
      1e-3, 1.0, read_only=True),
    P('autostart', 'bool', True, 'configure and activate at start (plain ros2 run)',
      read_only=True),
    P('diagnostics_period_s', 'float', 1.0, '/diagnostics period', 's', 0.05, 60.0,
      read_only=True),
), summary='plays one trajectory of a library as /pam/reference', lifecycle=True)
