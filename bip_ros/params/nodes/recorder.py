"""recorder: one rosbag2 (MCAP) bag per demonstration, /recorder/start and /recorder/stop."""
from bip_ros.params.spec import NodeSpec, ParamSpec as P

__all__ = ['CUSTOM_FIELDS', 'SPEC']

#: custom_data of each bag, read when the bag starts (settable between demonstrations)
CUSTOM_FIELDS = ('participant', 'trajectory_id', 'repetition', 'speed')

SPEC = NodeSpec('recorder', (
    P('out_dir', 'str', 'recordings', 'bags go into <out_dir>/<prefix>_NNN', read_only=True),
    P('prefix', 'str', 'demo', 'bag name prefix (letters, digits, _ . -)', read_only=True),
    P('topics', 'str[]', ['human/right_hand', 'pam/reference', 'pam/state'],
      'topics to record (relative: in the node namespace; stored in the bag as /<name>)',
      read_only=True),
    P('types', 'str[]', [''], "message types per topic; ['']: the known types of these topics",
      read_only=True),
    P('chunk_size', 'int', 16384, 'MCAP chunk size; a kill loses at most one chunk', 'bytes',
      512, 64 * 1024 * 1024, read_only=True),
    P('min_free_bytes', 'int', 64 * 1024 * 1024, 'a new bag starts only with this much free '
      'space in out_dir (after a write error: until it is back)', 'bytes', 0, 2**62,
      read_only=True),
    P('gap_periods', 'float', 3.0, 'an inter-arrival time above this many typical periods of a '
      'topic is a gap (counted in custom_data and diagnostics)', '', 1.5, 1000.0,
      read_only=True),
    *(P(key, 'str', '', f'custom_data {key} of the next bag', dynamic=True)
      for key in CUSTOM_FIELDS),
), summary='one rosbag2 (MCAP) bag per demonstration')
