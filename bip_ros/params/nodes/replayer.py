"""replayer: plays a bag's /human/right_hand into the graph.

Its writable parameters take effect at once: ``restamp``, ``frame_id`` from the next message,
``publish_tracking`` at the next start / end of the bag, ``loop`` at the end of the bag,
``clock_rate_hz`` from the next /clock tick, ``start_delay_s`` at the next start. ``bag``,
``rate``, ``publish_clock`` and ``autoplay`` set up the replay and are fixed.
"""
from bip_ros.params.spec import NodeSpec, ParamSpec as P

__all__ = ['CLOCK', 'SPEC']

CLOCK = ('auto', 'true', 'false')

SPEC = NodeSpec('replayer', (
    P('bag', 'str', '', 'bag directory; empty: the first bundled bag (bags/)', read_only=True),
    P('rate', 'float', 1.0, 'playback speed (1.0 = real time); != 1 publishes /clock for '
      'use_sim_time', '', 0.01, 100.0, read_only=True),
    P('restamp', 'bool', True, 'stamp messages with the send time (else time since the bag '
      'start)', dynamic=True),
    P('publish_tracking', 'bool', True, 'publish /human/tracking True at the start, False at '
      'the end', dynamic=True),
    P('publish_clock', 'str', 'auto', 'publish /clock: auto (when rate != 1), true or false',
      choices=CLOCK, read_only=True),
    P('clock_rate_hz', 'float', 100.0, '/clock rate (wall clock)', 'Hz', 1.0, 1000.0, dynamic=True),
    P('start_delay_s', 'float', 1.0, 'wall time before the first sample', 's', 0.0, 600.0, dynamic=True),
    P('autoplay', 'bool', True, 'play after start_delay_s; false: wait for /replayer/start',
      read_only=True),
    P('loop', 'bool', False, 'start the bag again at its end', dynamic=True),
    P('frame_id', 'str', 'base_link', 'frame of the published messages', dynamic=True),
), summary="plays a bag's /human/right_hand into the graph")
