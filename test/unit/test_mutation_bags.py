"""The bag reader's behaviour that mutation testing found unpinned (docs/MUTATION.md), one
behaviour per test: intact bags read without falling back to recovery, what each kind of bad
input is told apart by, which stamps become the times, and how muscles are matched.

Bags are written directly with rosbags so each test controls every message, stamp and type.
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from bip_ros.io import bags
from bip_ros.io.bags import (BagError, BagRecoveryWarning, find_bags, load_demonstration,
                             read_recording, read_streams, write_recording)
from bip_ros.io.bags.errors import one_line
from bip_ros.io.recording import Recording

T0 = 1_700_000_000_000_000_007          # odd ns: not a float64 value, so ns must stay int64
JS = 'sensor_msgs/msg/JointState'
PT = 'geometry_msgs/msg/PointStamped'
GARBAGE = b'\x00\x01\x00\x00' + b'\xff' * 12   # a CDR header, then nonsense: undecodable


def write_bag(path: Path, topics, messages) -> Path:
    """A bag written with rosbags: ``topics`` [(name, type)], ``messages`` [(i, log ns, msg)]
    (``msg`` a message object or raw bytes)."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = bags.typestore()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = [writer.add_connection(name, msgtype, typestore=store) for name, msgtype in topics]
        for i, ns, msg in messages:
            data = msg if isinstance(msg, bytes) else store.serialize_cdr(msg, topics[i][1])
            writer.write(conns[i], ns, data)
    return path


def header(ns: int):
    T = bags.typestore().types
    return T['std_msgs/msg/Header'](
        stamp=T['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9),
        frame_id='world')


def joint_state(ns: int, names, position):
    return bags.typestore().types[JS](
        header=header(ns), name=list(names), position=np.asarray(position, float),
        velocity=np.zeros(0), effort=np.zeros(0))


def point(ns: int, x, y, z):
    T = bags.typestore().types
    return T[PT](header=header(ns), point=T['geometry_msgs/msg/Point'](x=x, y=y, z=z))


def js_bag(path: Path, n=10, bad=None) -> Path:
    """One JointState topic ``/js`` (joints a, b; positions k, -k) every 10 ms from T0, with
    message ``bad`` replaced by undecodable bytes."""
    msgs = [(0, T0 + k * 10**7, GARBAGE if k == bad else joint_state(T0 + k * 10**7, 'ab', [k, -k]))
            for k in range(n)]
    return write_bag(path, [('/js', JS)], msgs)


def deserializer_reason(data: bytes) -> str:
    """What the CDR deserializer says about ``data`` (as the reader quotes it)."""
    try:
        bags.typestore().deserialize_cdr(data, JS)
    except Exception as exc:  # noqa: BLE001 - whatever rosbags raises is the reason
        return one_line(exc)
    raise AssertionError('GARBAGE decoded')


def three_topic_bag(path: Path, ref_names='ab', state_names='ab', hand_type=PT) -> Path:
    """A demonstration-shaped bag without the start-time key: hand (or a JointState in its
    place), reference and state, 5 messages each; reference positions (10 a, 20 b) by name."""
    msgs = []
    for k in range(5):
        ns = T0 + k * 10**8
        msgs.append((0, ns, point(ns, k, 0.0, 1.0) if hand_type == PT
                     else joint_state(ns, 'xy', [k, k])))
        msgs.append((1, ns, joint_state(ns, ref_names, [{'a': 10, 'b': 20, 'c': 30}[n]
                                                        for n in ref_names])))
        msgs.append((2, ns, joint_state(ns, state_names, [1.0] * len(state_names))))
    return write_bag(path, [(bags.HAND_TOPIC, hand_type), (bags.REFERENCE_TOPIC, JS),
                            (bags.STATE_TOPIC, JS)], msgs)


# ------------------------------------------------------------------ intact bags: no recovery

def test_intact_bags_are_read_by_rosbags_without_a_recovery_warning(tmp_path):
    rng = np.random.default_rng(3)
    t = np.arange(30) / 30.0
    rec = Recording(hand_t=t, hand=rng.normal(size=(30, 3)), reference_t=t,
                    reference=rng.uniform(0, 6e5, (30, 2)), state_t=t,
                    state=rng.uniform(0, 6e5, (30, 2)), muscle_names=['m0', 'm1'],
                    info={'participant': 'P3'})
    path = write_recording(tmp_path / 'b', rec)
    with warnings.catch_warnings():
        warnings.simplefilter('error')  # the recovery path would warn: fail instead
        got = read_recording(path)
        one = read_streams(path, [bags.STATE_TOPIC])  # one topic of three
        data, _, info = load_demonstration(path)
    assert got.info == info == {'participant': 'P3'}
    np.testing.assert_array_equal(got.state, rec.state)
    assert list(one) == [bags.STATE_TOPIC]
    np.testing.assert_array_equal(one[bags.STATE_TOPIC].values, rec.state)
    np.testing.assert_allclose(data[:, 3:], rec.state, rtol=1e-4)  # stamps rounded to ns


def test_a_bad_message_in_an_intact_bag_is_an_error_not_a_shorter_stream(tmp_path):
    bag = js_bag(tmp_path / 'b', bad=6)
    with pytest.raises(BagError) as err:
        read_streams(bag, ['/js'])
    assert str(err.value) == f'{bag}: topic /js message 6: {deserializer_reason(GARBAGE)}'


# --------------------------------------------------------------------------- recovered bags

def test_a_damaged_tail_of_a_recovered_bag_gives_the_prefix_with_a_warning(tmp_path):
    bag = js_bag(tmp_path / 'b', bad=6)
    (bag / 'metadata.yaml').unlink()  # rosbags cannot open it: the recovery path reads it
    with pytest.warns(BagRecoveryWarning) as caught:
        got = read_streams(bag, ['/js'])['/js']
    np.testing.assert_array_equal(got.values, [[k, -k] for k in range(6)])
    np.testing.assert_allclose(got.t, np.arange(6) * 0.01, rtol=0, atol=1e-9)
    [warning] = caught.list
    text = str(warning.message)
    assert text.startswith(f'{bag}: damaged bag read up to its last complete chunk (')
    assert 'metadata' in text  # rosbags' reason for giving up on the bag
    # attributed to a caller, not to the reader (mutmut's trampoline frames rule out checking
    # for this file exactly)
    assert 'bip_ros' not in Path(warning.filename).parts, warning.filename


def test_a_recovered_bag_whose_first_message_is_bad_is_an_error(tmp_path):
    bag = js_bag(tmp_path / 'b', bad=0)
    (bag / 'metadata.yaml').unlink()
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', BagRecoveryWarning)
        with pytest.raises(BagError) as err:
            read_streams(bag, ['/js'])
    assert str(err.value) == f'{bag / "b.mcap"}: topic /js message 0: ' \
                             f'{deserializer_reason(GARBAGE)}'


def test_a_failure_inside_the_recovery_path_is_a_bag_error_naming_both_reasons(tmp_path,
                                                                               monkeypatch):
    from bip_ros.io.bags import read as reader

    def broken(bag, topics):
        raise RuntimeError('simulated fault in the mcap reader')

    bag = js_bag(tmp_path / 'b')
    (bag / 'metadata.yaml').unlink()
    monkeypatch.setattr(reader, 'recover_with_mcap', broken)
    with pytest.raises(BagError) as err:
        read_streams(bag, ['/js'])
    text = str(err.value)
    assert text.startswith(f'{bag}: unreadable (simulated fault in the mcap reader); rosbags: ')
    assert 'metadata' in text


# ------------------------------------------------------------------------- bad topics, types

def test_a_topic_with_two_message_types_is_refused(tmp_path):
    bag = write_bag(tmp_path / 'b', [('/x', PT), ('/x', JS)], [(0, T0, point(T0, 1, 2, 3))])
    with pytest.raises(BagError) as err:
        read_streams(bag, ['/x'])
    assert str(err.value) == f'{bag}: topic /x has two message types ({PT}, {JS})'


def test_a_topic_without_messages_is_refused(tmp_path):
    bag = write_bag(tmp_path / 'b', [('/js', JS), ('/empty', JS)],
                    [(0, T0 + k, joint_state(T0 + k, 'a', [k])) for k in range(3)])
    with pytest.raises(BagError) as err:
        read_streams(bag, ['/js', '/empty'])
    assert str(err.value) == f'{bag}: topic /empty has no messages'


def test_an_unsupported_type_error_lists_the_supported_types(tmp_path):
    store = bags.typestore()
    bag = write_bag(tmp_path / 'b', [('/f', 'std_msgs/msg/Float64')],
                    [(0, T0, store.types['std_msgs/msg/Float64'](data=1.0))])
    with pytest.raises(BagError) as err:
        read_streams(bag, ['/f'])
    assert str(err.value) == (f'{bag}: topic /f has type std_msgs/msg/Float64; supported: '
                              f'{PT}, geometry_msgs/msg/PoseStamped, {JS}')


def test_joint_states_with_more_names_than_positions_are_refused(tmp_path):
    msgs = [(0, T0, joint_state(T0, 'ab', [1, 2])), (0, T0 + 1, joint_state(T0 + 1, 'abc', [1, 2]))]
    bag = write_bag(tmp_path / 'b', [('/js', JS)], msgs)
    with pytest.raises(BagError) as err:
        read_streams(bag, ['/js'])
    assert str(err.value) == f'{bag}: topic /js message 1: 3 names but 2 positions'


def test_joint_states_whose_joints_change_are_refused(tmp_path):
    msgs = [(0, T0, joint_state(T0, 'ab', [1, 2])), (0, T0 + 1, joint_state(T0 + 1, 'ac', [1, 2]))]
    bag = write_bag(tmp_path / 'b', [('/js', JS)], msgs)
    with pytest.raises(BagError) as err:
        read_streams(bag, ['/js'])
    assert str(err.value) == f'{bag}: topic /js message 1: joint names differ from the first message'


def test_asking_for_no_topics_is_an_error(tmp_path):
    with pytest.raises(BagError) as err:
        read_streams(tmp_path / 'b', [])
    assert str(err.value) == f'{tmp_path / "b"}: no topics asked for'


# ----------------------------------------------------------------------------------- stamps

def test_times_come_from_header_stamps_not_log_times(tmp_path):
    # logged 3 ms late, with a jitter: the header stamps (every 10 ms) are the times
    msgs = [(0, T0 + k * 10**7 + 3_000_000 + 1000 * (k % 3), joint_state(T0 + k * 10**7, 'a', [k]))
            for k in range(8)]
    bag = write_bag(tmp_path / 'b', [('/js', JS)], msgs)
    t = read_streams(bag, ['/js'])['/js'].t
    np.testing.assert_allclose(t, np.arange(8) * 0.01, rtol=0, atol=1e-12)


def test_unstamped_headers_fall_back_to_log_times_to_the_nanosecond(tmp_path):
    log = [T0 + k * 10_000_001 for k in range(8)]   # odd ns steps from an odd start
    msgs = [(0, ns, joint_state(0, 'a', [k])) for k, ns in enumerate(log)]
    bag = write_bag(tmp_path / 'b', [('/js', JS)], msgs)
    t = read_streams(bag, ['/js'])['/js'].t
    np.testing.assert_allclose(t, [(ns - T0) * 1e-9 for ns in log], rtol=0, atol=1e-12)


# ------------------------------------------------------------- read_recording: muscle names

def test_reference_muscles_are_matched_to_the_state_by_name(tmp_path):
    got = read_recording(three_topic_bag(tmp_path / 'b', ref_names='ba', state_names='ab'))
    assert got.muscle_names == ['a', 'b']
    np.testing.assert_array_equal(got.reference, [[10, 20]] * 5)   # a then b, as the state
    np.testing.assert_allclose(got.hand_t, np.arange(5) * 0.1, rtol=0, atol=1e-12)


def test_reference_and_state_naming_different_muscles_are_refused(tmp_path):
    bag = three_topic_bag(tmp_path / 'b', ref_names='ac', state_names='ab')
    with pytest.raises(BagError) as err:
        read_recording(bag)
    assert str(err.value) == (f'{bag}: {bags.REFERENCE_TOPIC} and {bags.STATE_TOPIC} name '
                              f'different muscles')


def test_a_hand_topic_without_positions_is_refused(tmp_path):
    bag = three_topic_bag(tmp_path / 'b', hand_type=JS)
    with pytest.raises(BagError) as err:
        read_recording(bag)
    assert str(err.value) == f'{bag}: topic {bags.HAND_TOPIC} does not carry positions'


# ------------------------------------------------------------------------ load_demonstration

def test_load_demonstration_refuses_one_topic_for_both_roles(tmp_path):
    with pytest.raises(BagError) as err:
        load_demonstration(tmp_path / 'b', observed_topic='/js', controlled_topic='/js')
    assert str(err.value) == f'{tmp_path / "b"}: observed and controlled topics are both /js'


def test_load_demonstration_refuses_an_observed_topic_that_is_not_a_position(tmp_path):
    bag = three_topic_bag(tmp_path / 'b')
    with pytest.raises(BagError) as err:
        load_demonstration(bag, observed_topic=bags.REFERENCE_TOPIC)
    assert str(err.value) == (f'{bag}: observed topic {bags.REFERENCE_TOPIC} must carry a '
                              f'position (x, y, z), it has 2 values')


def test_load_demonstration_keeps_the_hands_own_samples_when_the_hand_starts_first(tmp_path):
    # no start-time key (origin: the earliest stamp); the hand at 30 Hz from 0 s with values
    # that interpolation would change, the pressures (linear in t) from 0.05 s
    rng = np.random.default_rng(5)
    hand = rng.normal(size=(30, 3))
    msgs = []
    for k in range(30):
        ns = T0 + round(k * 1e9 / 30)
        msgs.append((0, ns, point(ns, *hand[k])))
    for k in range(100):
        ns = T0 + 50_000_000 + k * 10**7
        msgs.append((1, ns, joint_state(ns, 'a', [1e5 + 1e4 * (0.05 + k * 0.01)])))
    bag = write_bag(tmp_path / 'b', [(bags.HAND_TOPIC, PT), (bags.STATE_TOPIC, JS)], msgs)
    data, names, info = load_demonstration(bag)
    assert names == ['hand_x', 'hand_y', 'hand_z', 'a'] and info == {}
    # hand samples 2 (0.0667 s) ... 29 (0.9667 s) lie within the state's span [0.05, 1.04] s
    np.testing.assert_allclose(data[:, :3], hand[2:], rtol=0, atol=1e-6)  # stamps: whole ns
    np.testing.assert_allclose(data[:, 3], 1e5 + 1e4 * np.arange(2, 30) / 30, rtol=1e-12)


def test_load_demonstration_of_streams_that_do_not_overlap_is_a_bag_error(tmp_path):
    msgs = [(0, T0 + k * 10**7, point(T0 + k * 10**7, k, 0, 0)) for k in range(5)]
    msgs += [(1, T0 + 10**9 + k * 10**7, joint_state(T0 + 10**9 + k * 10**7, 'a', [k]))
             for k in range(5)]
    bag = write_bag(tmp_path / 'b', [(bags.HAND_TOPIC, PT), (bags.STATE_TOPIC, JS)], msgs)
    with pytest.raises(BagError) as err:
        load_demonstration(bag)
    assert str(err.value).startswith(f'{bag}: resample: streams do not overlap in time')


# -------------------------------------------------------------------------------- find_bags

def test_a_folder_with_only_metadata_is_found_as_a_bag(tmp_path):
    # the MCAP file lost: still a bag (reading it then names the missing data)
    folder = tmp_path / 'set'
    (folder / 'lost').mkdir(parents=True)
    (folder / 'lost' / 'metadata.yaml').write_text('rosbag2_bagfile_information: {}\n')
    (folder / 'notes').mkdir()
    assert find_bags(folder) == [folder / 'lost']
    assert find_bags(folder / 'lost') == [folder / 'lost']
