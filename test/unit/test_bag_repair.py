"""``bip-ros bags repair`` (issue 10 item 6): the bag of a killed recorder (a ChunkedBagWriter
abandoned mid-write: no footer, no index, no metadata.yaml) is rebuilt so that rosbags and
mcap's indexed reader open it, with every message of the complete chunks."""
from __future__ import annotations

import shutil

import numpy as np
from rosbags.rosbag2 import Reader

from bip_ros.cli.main import main
from bip_ros.io.bags import ChunkedBagWriter, read_streams, typestore
from bip_ros.io.bags.repair import opens_cleanly, repair_bag

N = 600


def _abandoned_bag(tmp_path):
    """Write N JointStates with small flushed chunks, copy the directory as a SIGKILL would
    leave it (what reached the OS), then close the original."""
    from rosbags.typesys.stores.ros2_jazzy import builtin_interfaces__msg__Time as Time
    from rosbags.typesys.stores.ros2_jazzy import sensor_msgs__msg__JointState as JointState
    from rosbags.typesys.stores.ros2_jazzy import std_msgs__msg__Header as Header
    ts = typestore()
    live = tmp_path / 'live'
    w = ChunkedBagWriter(live, {'participant': 'P3'}, chunk_size=2048, flush=True).open()
    conn = w.add_connection('/pam/state', 'sensor_msgs/msg/JointState')
    hand = w.add_connection('/human/right_hand', 'geometry_msgs/msg/PointStamped')
    t0 = 1_700_000_000_000_000_000
    for k in range(N):
        ns = t0 + k * 10_000_000
        msg = JointState(header=Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9),
                                       frame_id=''), name=['a', 'b'],
                         position=np.array([k, 2.0 * k]), velocity=np.zeros(0),
                         effort=np.zeros(0))
        w.write(conn, ns, ts.serialize_cdr(msg, 'sensor_msgs/msg/JointState'))
        if k == 0:
            w.write(hand, ns, b'\x00\x01\x00\x00' + bytes(40))
    killed = tmp_path / 'killed'
    shutil.copytree(live, killed)
    w.close()
    return killed


def test_repair_makes_a_killed_recorders_bag_open_everywhere(tmp_path, capsys):
    bag = _abandoned_bag(tmp_path)
    assert not (bag / 'metadata.yaml').exists() and not opens_cleanly(bag)
    assert main(['bags', 'repair', str(bag)]) == 0
    print(capsys.readouterr().out)
    assert opens_cleanly(bag) and (bag / 'metadata.yaml').is_file()
    with Reader(bag) as reader:
        n_state = sum(1 for c, _, _ in reader.messages() if c.topic == '/pam/state')
        topics = {c.topic: c.msgtype for c in reader.connections}
    assert topics['/pam/state'] == 'sensor_msgs/msg/JointState'
    assert N * 0.8 < n_state <= N                       # the complete chunks
    from mcap.reader import make_reader
    mcap_file = next(bag.glob('*.mcap'))
    with open(mcap_file, 'rb') as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == n_state + 1
        got = [m.log_time for _, _, m in reader.iter_messages(topics=['/pam/state'])]
    assert got == sorted(got) and len(got) == n_state
    streams = read_streams(bag, ['/pam/state'])
    values = streams['/pam/state'].values
    np.testing.assert_allclose(values[:, 0], np.arange(len(values)))
    assert list(bag.glob('*.damaged'))                  # the original is kept
    assert repair_bag(bag).repaired is False            # a second run has nothing to do


def test_repair_refuses_what_is_not_a_bag(tmp_path):
    (tmp_path / 'x').mkdir()
    (tmp_path / 'x' / 'x.mcap').write_bytes(b'garbage' * 10)
    assert main(['bags', 'repair', str(tmp_path / 'x')]) == 2
    assert main(['bags', 'repair', str(tmp_path / 'nope')]) == 2
