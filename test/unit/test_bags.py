"""bip_ros.io.bags: round trips through rosbags and mcap, metadata, damaged bags, loading.

Resampling is tested in test_timeseries.py."""
from __future__ import annotations

import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from bip_ros.io import bags
from bip_ros.io.bags import (BagError, BagRecoveryWarning, find_bags, load_demonstration,
                             read_recording, read_streams, write_recording)
from bip_ros.io.recording import Recording

START_NS = 1_700_000_000_123_456_789
MUSCLES = [f'muscle_{i:02d}' for i in range(27)]


def make_recording(duration=2.0, seed=0, info=None, n_muscles=27) -> Recording:
    rng = np.random.default_rng(seed)
    names = MUSCLES[:n_muscles]
    hand_t = np.arange(int(duration * 30)) / 30.0
    ref_t = np.arange(int(duration * 10)) / 10.0
    state_t = np.arange(int(duration * 100)) / 100.0
    return Recording(
        hand_t=hand_t, hand=rng.normal(0.3, 0.1, (len(hand_t), 3)),
        reference_t=ref_t, reference=rng.uniform(0, 6e5, (len(ref_t), n_muscles)),
        state_t=state_t, state=rng.uniform(0, 6e5, (len(state_t), n_muscles)),
        muscle_names=names,
        info=info if info is not None else {'participant': 'P2', 'trajectory': '7',
                                            'repetition': '1', 'speed': 'fast'})


@pytest.fixture(scope='module')
def written(tmp_path_factory):
    """One bag written once with small chunks, shared read-only by the tests below."""
    root = tmp_path_factory.mktemp('bags')
    rec = make_recording()
    path = write_recording(root / 'demo', rec, start_time_ns=START_NS, chunk_size=4096)
    return path, rec


def copy_bag(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


# ---------------------------------------------------------------------------------- round trip

def test_round_trip_rosbags(written):
    path, rec = written
    got = read_recording(path)
    assert got.muscle_names == rec.muscle_names
    assert got.info == rec.info
    for name in ('hand', 'reference', 'state'):
        np.testing.assert_array_equal(getattr(got, name), getattr(rec, name))
        np.testing.assert_allclose(getattr(got, f'{name}_t'), getattr(rec, f'{name}_t'),
                                   rtol=0, atol=1e-9)


def test_round_trip_independent_mcap_reader(written):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path, rec = written
    files = list(path.glob('*.mcap'))
    assert len(files) == 1
    got: dict[str, list] = {}
    with open(files[0], 'rb') as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            stamp = decoded.header.stamp.sec * 10**9 + decoded.header.stamp.nanosec
            assert stamp == message.log_time  # header stamp and log time agree
            got.setdefault(channel.topic, []).append((schema.name, stamp, decoded))
    assert set(got) == {'/human/right_hand', '/pam/reference', '/pam/state'}

    def expected_ns(t):
        return [START_NS + int(round(x * 1e9)) for x in t]

    hand = got['/human/right_hand']
    assert {s for s, _, _ in hand} == {'geometry_msgs/msg/PointStamped'}
    assert [ns for _, ns, _ in hand] == expected_ns(rec.hand_t)
    np.testing.assert_array_equal([[m.point.x, m.point.y, m.point.z] for _, _, m in hand],
                                  rec.hand)
    assert {m.header.frame_id for _, _, m in hand} == {'base_link'}
    for topic, t, values in (('/pam/reference', rec.reference_t, rec.reference),
                             ('/pam/state', rec.state_t, rec.state)):
        msgs = got[topic]
        assert {s for s, _, _ in msgs} == {'sensor_msgs/msg/JointState'}
        assert [ns for _, ns, _ in msgs] == expected_ns(t)
        assert all(list(m.name) == MUSCLES for _, _, m in msgs)
        np.testing.assert_array_equal([list(m.position) for _, _, m in msgs], values)


def test_metadata_has_what_ros2_bag_info_reads(written):
    path, rec = written
    meta = yaml.safe_load((path / 'metadata.yaml').read_text())
    info = meta['rosbag2_bagfile_information']
    assert info['version'] == 9
    assert info['storage_identifier'] == 'mcap'
    n = len(rec.hand_t) + len(rec.reference_t) + len(rec.state_t)
    assert info['message_count'] == n
    assert info['starting_time']['nanoseconds_since_epoch'] == START_NS
    assert info['duration']['nanoseconds'] == int(round(rec.state_t[-1] * 1e9))
    assert info['compression_format'] == ''
    assert 'compression_mode' in info
    assert info['relative_file_paths'] == ['demo.mcap']
    assert info['files'][0]['path'] == 'demo.mcap'
    assert info['files'][0]['message_count'] == n
    assert isinstance(info['ros_distro'], str) and info['ros_distro']
    custom = info['custom_data']
    assert all(isinstance(k, str) and isinstance(v, str) for k, v in custom.items())
    assert {k: v for k, v in custom.items() if k != bags.START_TIME_KEY} == rec.info
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert topics['/human/right_hand']['message_count'] == len(rec.hand_t)
    assert topics['/pam/state']['topic_metadata']['type'] == 'sensor_msgs/msg/JointState'
    reliability = {}
    for name, entry in topics.items():
        md = entry['topic_metadata']
        assert md['serialization_format'] == 'cdr'
        assert md['type_description_hash'].startswith('RIHS01_')
        profiles = md['offered_qos_profiles']
        assert isinstance(profiles, list) and len(profiles) == 1  # v9: a YAML list, not a string
        profile = profiles[0]
        assert profile['history'] == 'keep_last' and profile['depth'] > 0
        assert profile['durability'] == 'volatile'
        reliability[name] = profile['reliability']
    assert reliability == {'/human/right_hand': 'best_effort', '/pam/reference': 'reliable',
                           '/pam/state': 'best_effort'}


def test_times_not_starting_at_zero_survive(tmp_path):
    rec = make_recording(duration=0.5)
    shifted = Recording(rec.hand_t + 0.75, rec.hand, rec.reference_t + 0.5, rec.reference,
                        rec.state_t + 0.25, rec.state, rec.muscle_names, rec.info)
    write_recording(tmp_path / 'b', shifted, start_time_ns=START_NS)
    got = read_recording(tmp_path / 'b')
    for name in ('hand', 'reference', 'state'):
        np.testing.assert_allclose(getattr(got, f'{name}_t'), getattr(shifted, f'{name}_t'),
                                   rtol=0, atol=1e-9)


def test_empty_info_and_default_start(tmp_path):
    rec = make_recording(duration=0.5, info={})
    write_recording(tmp_path / 'b', rec)
    got = read_recording(tmp_path / 'b')
    assert got.info == {}
    np.testing.assert_allclose(got.state_t, rec.state_t, atol=1e-9, rtol=0)


def test_refuses_to_overwrite_and_leaves_no_temp(tmp_path, written):
    path, rec = written
    target = tmp_path / 'b'
    write_recording(target, rec)
    before = sorted(p.name for p in tmp_path.iterdir())
    with pytest.raises(BagError, match='exists already'):
        write_recording(target, rec)
    assert sorted(p.name for p in tmp_path.iterdir()) == before == ['b']


def test_crash_while_writing_leaves_nothing_under_final_name(tmp_path, monkeypatch):
    rec = make_recording(duration=1.0)
    store = bags.typestore()
    real = type(store).serialize_cdr
    calls = {'n': 0}

    def failing(self, message, typename, *args, **kwargs):
        calls['n'] += 1
        if calls['n'] > 50:
            raise RuntimeError('simulated crash')
        return real(self, message, typename, *args, **kwargs)

    monkeypatch.setattr(type(store), 'serialize_cdr', failing)
    with pytest.raises(BagError, match='simulated crash'):
        write_recording(tmp_path / 'b', rec)
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------------------- bad input

def test_missing_topic_is_named(written):
    path, _ = written
    with pytest.raises(BagError) as err:
        read_recording(path, state_topic='/pam/measured')
    assert '/pam/measured' in str(err.value) and str(path) in str(err.value)
    with pytest.raises(BagError, match='/nope'):
        read_streams(path, ['/human/right_hand', '/nope'])
    with pytest.raises(BagError, match='/nope'):
        load_demonstration(path, controlled_topic='/nope')


def test_bag_written_with_other_topic_names(tmp_path):
    write_recording(tmp_path / 'b', make_recording(duration=0.5), hand_topic='/tracker/hand')
    with pytest.raises(BagError, match='/human/right_hand'):
        read_recording(tmp_path / 'b')
    assert read_recording(tmp_path / 'b', hand_topic='/tracker/hand').hand.shape == (15, 3)


@pytest.mark.parametrize('case', ['no_dir', 'file_not_dir', 'empty_dir', 'empty_mcap',
                                  'missing_mcap', 'garbage_mcap', 'garbage_yaml_no_mcap'])
def test_unreadable_bags_raise_bag_error(tmp_path, written, case):
    src, _ = written
    bag = tmp_path / 'bag'
    named = None
    if case == 'no_dir':
        named = bag
    elif case == 'file_not_dir':
        bag.write_text('x')
        named = bag
    elif case == 'empty_dir':
        bag.mkdir()
        named = bag
    elif case == 'empty_mcap':
        copy_bag(src, bag)
        (bag / 'demo.mcap').write_bytes(b'')
        named = bag / 'demo.mcap'
    elif case == 'missing_mcap':
        copy_bag(src, bag)
        (bag / 'demo.mcap').unlink()
        named = bag
    elif case == 'garbage_mcap':
        copy_bag(src, bag)
        (bag / 'demo.mcap').write_bytes(b'this is not an mcap file at all' * 10)
        named = bag / 'demo.mcap'
    elif case == 'garbage_yaml_no_mcap':
        bag.mkdir()
        (bag / 'metadata.yaml').write_text(': : [')
        named = bag
    with pytest.raises(BagError) as err:
        read_recording(bag)
    message = str(err.value)
    assert str(named) in message
    assert '\n' not in message


def test_metadata_missing_but_mcap_complete_is_recovered(tmp_path, written):
    src, rec = written
    bag = copy_bag(src, tmp_path / 'bag')
    (bag / 'metadata.yaml').unlink()
    with pytest.warns(BagRecoveryWarning):
        got = read_recording(bag)
    np.testing.assert_array_equal(got.state, rec.state)
    np.testing.assert_array_equal(got.hand, rec.hand)
    assert got.info == rec.info  # from the MCAP file's own rosbag2 metadata record


def _is_prefix(got_t, got_x, t, x):
    n = len(got_t)
    return (n <= len(t) and np.allclose(got_t, t[:n], atol=1e-9, rtol=0)
            and np.array_equal(got_x, x[:n]))


def _read_damaged(bag):
    """read_recording on a damaged bag: a Recording, or None for a BagError; nothing else."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', BagRecoveryWarning)
        try:
            return read_recording(bag)
        except BagError as exc:
            assert '\n' not in str(exc)
            return None


def test_truncated_bags_give_a_prefix_or_bag_error(tmp_path, written):
    src, rec = written
    size = (src / 'demo.mcap').stat().st_size
    offsets = sorted({0, 3, 8, 40, 200, size // 8, size // 4, size // 3, size // 2,
                      2 * size // 3, 3 * size // 4, 7 * size // 8, size - 200, size - 30,
                      size - 8, size - 1})
    outcomes = []
    for i, offset in enumerate(offsets):
        for drop_yaml in (False, True) if i % 3 == 0 else (i % 2 == 1,):
            bag = copy_bag(src, tmp_path / f'cut{offset}_{int(drop_yaml)}')
            with open(bag / 'demo.mcap', 'r+b') as fh:
                fh.truncate(offset)
            if drop_yaml:
                (bag / 'metadata.yaml').unlink()
            got = _read_damaged(bag)
            outcomes.append((offset, drop_yaml, got is not None))
            if got is None:
                continue
            assert got.muscle_names == rec.muscle_names
            for name in ('hand', 'reference', 'state'):
                assert _is_prefix(getattr(got, f'{name}_t'), getattr(got, name),
                                  getattr(rec, f'{name}_t'), getattr(rec, name)), (offset, name)
    # the recovery path must actually recover something, and refuse the hopeless cases
    assert any(ok for off, _, ok in outcomes if off < size // 2 + 1 and off > 200)
    assert any(ok for _, drop, ok in outcomes if drop)
    assert not any(ok for off, _, ok in outcomes if off <= 200)


def test_truncated_bag_recovers_most_messages(tmp_path, written):
    src, rec = written
    bag = copy_bag(src, tmp_path / 'bag')
    size = (bag / 'demo.mcap').stat().st_size
    with open(bag / 'demo.mcap', 'r+b') as fh:
        fh.truncate(int(size * 0.9))
    (bag / 'metadata.yaml').unlink()
    with pytest.warns(BagRecoveryWarning):
        got = read_recording(bag)
    # 4 KiB chunks: losing the last ~10 % of the file costs at most a chunk more than that
    assert 0.7 * len(rec.state_t) < len(got.state_t) < len(rec.state_t)


@settings(max_examples=25, deadline=None, derandomize=True)
@given(fraction=st.floats(0.0, 1.0), drop_yaml=st.booleans())
def test_any_truncation_gives_a_prefix_or_bag_error(tmp_path_factory, written, fraction,
                                                    drop_yaml):
    src, rec = written
    bag = copy_bag(src, tmp_path_factory.mktemp('cut') / 'bag')
    size = (bag / 'demo.mcap').stat().st_size
    with open(bag / 'demo.mcap', 'r+b') as fh:
        fh.truncate(int(fraction * size))
    if drop_yaml:
        (bag / 'metadata.yaml').unlink()
    got = _read_damaged(bag)
    if got is not None:
        for name in ('hand', 'reference', 'state'):
            assert _is_prefix(getattr(got, f'{name}_t'), getattr(got, name),
                              getattr(rec, f'{name}_t'), getattr(rec, name))


def test_corrupted_bytes_never_raise_anything_but_bag_error(tmp_path, written):
    """32 random bytes overwritten: a BagError (one line naming the bag), or a Recording. With
    the metadata, rosbags reads the bag, so a Recording has every message (no silent prefix);
    without it, the recovery path reads it, always with the warning."""
    src, rec = written
    data = (src / 'demo.mcap').read_bytes()
    full = [len(rec.hand_t), len(rec.reference_t), len(rec.state_t)]
    rng = np.random.default_rng(1)
    outcomes = []
    for k in range(12):
        bag = copy_bag(src, tmp_path / f'bad{k}')
        damaged = bytearray(data)
        start = int(rng.integers(0, len(data) - 64))
        damaged[start:start + 32] = rng.integers(0, 256, 32, dtype=np.uint8).tobytes()
        (bag / 'demo.mcap').write_bytes(bytes(damaged))
        if k % 2:
            (bag / 'metadata.yaml').unlink()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter('always')
            try:
                got = read_recording(bag)
            except BagError as exc:
                assert '\n' not in str(exc) and str(bag) in str(exc), k
                got = None
        warned = any(issubclass(w.category, BagRecoveryWarning) for w in caught)
        outcomes.append('error' if got is None else 'recording')
        if got is None:
            continue
        lengths = [len(got.hand_t), len(got.reference_t), len(got.state_t)]
        if k % 2 == 0:
            assert (warned, lengths) == (False, full), k
        else:
            assert warned, k
    # this seed damages some bags beyond reading and leaves others readable: both are checked
    assert sorted(set(outcomes)) == ['error', 'recording']


def _write_custom_bag(path: Path, topics, messages):
    """A bag written directly with rosbags: topics [(name, type)], messages [(i, ns, msg)]."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = bags.typestore()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = [writer.add_connection(name, msgtype, typestore=store)
                 for name, msgtype in topics]
        for i, ns, msg in messages:
            data = msg if isinstance(msg, bytes) else store.serialize_cdr(msg, topics[i][1])
            writer.write(conns[i], ns, data)


def _header(store, ns):
    return store.types['std_msgs/msg/Header'](
        stamp=store.types['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9),
        frame_id='world')


def _joint_state(store, ns, names, position):
    return store.types['sensor_msgs/msg/JointState'](
        header=_header(store, ns), name=list(names), position=np.asarray(position, float),
        velocity=np.zeros(0), effort=np.zeros(0))


def test_over_long_cdr_buffers_are_refused(tmp_path):
    store = bags.typestore()
    names = ['a', 'b']
    msgs = []
    for k in range(5):
        ns = 10**9 + k * 10**7
        msgs.append((0, ns, _joint_state(store, ns, names, [k, -k])))
        raw = store.serialize_cdr(_joint_state(store, ns, names, [k, k]),
                                  'sensor_msgs/msg/JointState')
        msgs.append((1, ns, bytes(raw) + bytes(16)))  # trailing garbage, as rclpy sometimes has
    _write_custom_bag(tmp_path / 'b', [('/ok', 'sensor_msgs/msg/JointState'),
                                       ('/long', 'sensor_msgs/msg/JointState')], msgs)
    assert read_streams(tmp_path / 'b', ['/ok'])['/ok'].values.shape == (5, 2)
    with pytest.raises(BagError, match='/long'):
        read_streams(tmp_path / 'b', ['/long'])


def test_read_streams_pose_point_and_joint_state(tmp_path):
    store = bags.typestore()
    T = store.types
    msgs = []
    for k in range(20):
        ns = 5 * 10**9 + k * 50_000_000
        pose = T['geometry_msgs/msg/PoseStamped'](
            header=_header(store, ns),
            pose=T['geometry_msgs/msg/Pose'](
                position=T['geometry_msgs/msg/Point'](x=k, y=2 * k, z=-k),
                orientation=T['geometry_msgs/msg/Quaternion'](x=0, y=0, z=0, w=1)))
        msgs.append((0, ns, pose))
        # joint names in a changing order: values must come back in the first message's order
        names = ['b', 'a'] if k % 2 else ['a', 'b']
        pos = [k + 100, k] if k % 2 else [k, k + 100]
        msgs.append((1, ns + 1000, _joint_state(store, ns + 1000, names, pos)))
    _write_custom_bag(tmp_path / 'b', [('/pose', 'geometry_msgs/msg/PoseStamped'),
                                       ('/js', 'sensor_msgs/msg/JointState')], msgs)
    streams = read_streams(tmp_path / 'b', ['/pose', '/js'])
    t, values, names = streams['/pose']
    assert names == ['x', 'y', 'z']
    np.testing.assert_array_equal(values, [[k, 2 * k, -k] for k in range(20)])
    np.testing.assert_allclose(t, np.arange(20) * 0.05, atol=1e-9)  # origin: earliest stamp
    t, values, names = streams['/js']
    assert names == ['a', 'b']
    np.testing.assert_array_equal(values, [[k, k + 100] for k in range(20)])
    np.testing.assert_allclose(t, np.arange(20) * 0.05 + 1e-6, atol=1e-9)


def test_unsupported_type_is_refused(tmp_path):
    store = bags.typestore()
    msgs = [(0, 10**9 + k, store.types['std_msgs/msg/Float64'](data=float(k))) for k in range(3)]
    _write_custom_bag(tmp_path / 'b', [('/f', 'std_msgs/msg/Float64')], msgs)
    with pytest.raises(BagError, match='std_msgs/msg/Float64'):
        read_streams(tmp_path / 'b', ['/f'])


def test_load_demonstration_columns_and_values(tmp_path):
    hand_t = 0.02 + np.arange(90) / 30.0                 # hand starts after the state
    state_t = np.arange(320) / 100.0
    ref_t = np.arange(32) / 10.0
    slopes = np.arange(1, 28) * 1000.0
    rec = Recording(hand_t=hand_t, hand=np.column_stack([hand_t, 2 * hand_t, np.ones(90)]),
                    reference_t=ref_t, reference=np.zeros((32, 27)),
                    state_t=state_t, state=1e5 + state_t[:, None] * slopes,
                    muscle_names=MUSCLES, info={'participant': 'P1'})
    write_recording(tmp_path / 'b', rec, start_time_ns=START_NS)
    data, names, info = load_demonstration(tmp_path / 'b')
    assert names == ['hand_x', 'hand_y', 'hand_z'] + MUSCLES
    assert info == {'participant': 'P1'}
    assert data.shape[1] == 30
    # the hand's own samples within the state's span (up to 3.19 s)
    inside = hand_t[hand_t <= state_t[-1] + 1e-9]
    assert data.shape[0] == len(inside)
    np.testing.assert_allclose(data[:, :3], rec.hand[:len(inside)], atol=1e-7)
    np.testing.assert_allclose(data[:, 3:], 1e5 + inside[:, None] * slopes, rtol=1e-9)
    data10, _, _ = load_demonstration(tmp_path / 'b', rate_hz=10.0)
    assert abs(data10.shape[0] - len(inside) / 3) <= 1


# ------------------------------------------------------------------------------- find_bags

def test_find_bags(tmp_path):
    rec = make_recording(duration=0.3)
    folder = tmp_path / 'set'
    for name in ('demo_10', 'demo_2', 'demo_1'):
        write_recording(folder / name, rec)
    (folder / 'notes').mkdir()
    (folder / 'readme.txt').write_text('x')
    (folder / '.demo_3.partial').mkdir()
    (folder / '.demo_3.partial' / 'metadata.yaml').write_text('x')
    found = find_bags(folder)
    assert [p.name for p in found] == ['demo_1', 'demo_2', 'demo_10']
    assert find_bags(folder / 'demo_2') == [folder / 'demo_2']
    only_mcap = tmp_path / 'raw'
    only_mcap.mkdir()
    (only_mcap / 'x.mcap').write_bytes(b'')
    assert find_bags(only_mcap) == [only_mcap]
    with pytest.raises(BagError, match='no bags'):
        find_bags(folder / 'notes')
    with pytest.raises(BagError, match='no such'):
        find_bags(tmp_path / 'missing')
    with pytest.raises(BagError, match='not a bag'):
        find_bags(folder / 'readme.txt')


def test_io_modules_do_not_import_rclpy():
    import subprocess
    import sys
    code = ('import sys, bip_ros.io.bags, bip_ros.io.csv_data, bip_ros.io.recording; '
            'bip_ros.io.bags.typestore(); import mcap.reader, mcap_ros2.decoder; '
            'sys.exit(int("rclpy" in sys.modules))')
    root = Path(__file__).resolve().parents[2]
    result = subprocess.run([sys.executable, '-c', code], cwd=root, capture_output=True)
    assert result.returncode == 0, result.stderr.decode()
