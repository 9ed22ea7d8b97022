"""replayer: plays a bag's /human/right_hand into the graph.

Its writable parameters are read once at start: a change takes effect when the node is
restarted.
"""
from bip_ros.params.spec import NodeSpec, ParamSpec as P

__all__ = ['CLOCK', 'SPEC']

CLOCK = ('auto', 'true', 'false')

SPEC = NodeSpec('replayer', (
    P('bag', 'str', '', 'bag directory; empty: the first bundled bag (bags/)', read_only=True),
    P('rate', 'float', 1.0, 'playback speed (1.0 = real time); != 1 publishes /clock for '
      'use_sim_time', '', 0.01, 100.0, read_only=True),
    P('restamp', 'bool', True, 'stamp messages with the send time (else time since the bag '
      'start)'),
    P('publish_tracking', 'bool', True, 'publish /human/tracking True at the start, False at '
      'the end'),
    P('publish_clock', 'str', 'auto', 'publish /clock: auto (when rate != 1), true or false',
      choices=CLOCK, read_only=True),
    P('clock_rate_hz', 'float', 100.0, '/clock rate (wall clock)', 'Hz', 1.0, 1000.0),
    P('start_delay_s', 'float', 1.0, 'wall time before the first sample', 's', 0.0, 600.0),
    P('autoplay', 'bool', True, 'play after start_delay_s; false: wait for /replayer/start',
      read_only=True),
    P('loop', 'bool', False, 'start the bag again at its end'),
    P('frame_id', 'str', 'base_link', 'frame of the published messages'),
), summary="plays a bag's /human/right_hand into the graph")
