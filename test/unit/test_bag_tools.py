"""bip-ros bags info / check (bip_ros.io.bags.info, .check): on bags written by
io/bags/write.py, with gaps, missing muscles, wrong rates, NaNs, truncated and corrupt files."""
from __future__ import annotations

import numpy as np
import pytest

from bip_ros.cli.main import main
from bip_ros.io.bags import write_recording
from bip_ros.io.bags.check import CheckRules, check_bag, parse_rate
from bip_ros.io.bags.info import ArrivalGaps, bag_info, find_gaps, format_info
from bip_ros.io.recording import Recording
from bip_ros.params import MuscleSet

START_NS = 1_700_000_000_000_000_000
MUSCLES = list(MuscleSet.load().names)


def make(duration=4.0, hand_hz=30.0, state_hz=100.0, drop=None, muscles=None, nan_at=None,
         info=None) -> Recording:
    """A demonstration: hand at ``hand_hz`` (samples in ``drop`` = (t0, t1) s removed),
    reference 10 Hz and state at ``state_hz`` for ``muscles`` (default all 27)."""
    names = MUSCLES if muscles is None else muscles
    rng = np.random.default_rng(1)
    hand_t = np.arange(int(duration * hand_hz)) / hand_hz
    if drop:
        hand_t = hand_t[(hand_t < drop[0]) | (hand_t > drop[1])]
    ref_t = np.arange(int(duration * 10)) / 10.0
    st_t = np.arange(int(duration * state_hz)) / state_hz
    state = rng.uniform(1e5, 3e5, (len(st_t), len(names)))
    if nan_at is not None:
        state[nan_at, 0] = np.nan
    return Recording(hand_t, rng.normal(0.3, 0.05, (len(hand_t), 3)), ref_t,
                     rng.uniform(1e5, 3e5, (len(ref_t), len(names))), st_t, state, list(names),
                     info or {'participant': 'P01', 'trajectory_id': 'T03'})


def bag(tmp_path, name='demo', **kw):
    return write_recording(tmp_path / name, make(**kw), start_time_ns=START_NS, chunk_size=4096)


def test_info_counts_rates_gaps_and_custom_data(tmp_path):
    info = bag_info(bag(tmp_path, drop=(1.0, 1.5)))
    hand = info.topics['/human/right_hand']
    assert info.topics['/pam/state'].count == 400
    assert info.topics['/pam/reference'].count == 40
    assert abs(info.topics['/pam/state'].rate_hz - 100.0) < 0.5
    assert hand.msgtype == 'geometry_msgs/msg/PointStamped'
    assert len(hand.gaps) == 1 and hand.gaps[0].length_s == pytest.approx(17 / 30, abs=1e-6)
    assert hand.gaps[0].start_s == pytest.approx(29 / 30, abs=1e-6)
    assert info.topics['/pam/state'].gaps == []
    assert info.custom_data['participant'] == 'P01'
    assert info.duration_s == pytest.approx(3.99, abs=1e-6)
    text = format_info(info)
    assert '1 gap(s), longest 0.567 s' in text and 'trajectory_id: T03' in text


def test_find_gaps_uses_the_typical_period():
    t = np.r_[np.arange(10) * 0.1, 1.2, 1.3]          # one interval of 0.3 s = 3 periods
    assert find_gaps(t)[1] == []                        # not above 3 periods
    period, gaps = find_gaps(np.r_[t, 1.75])            # 0.45 s > 3 x 0.1 s
    assert period == pytest.approx(0.1) and [g.start_s for g in gaps] == [1.3]
    period, gaps = find_gaps([0.0])
    assert np.isnan(period) and gaps == []



def test_arrival_gaps_survive_a_start_up_burst():
    """The recorder's live count (issue 12 follow-up): a burst of near-zero intervals at the
    start (queued messages delivered at once) is no typical period; a 100 Hz stream with one
    60 ms stall has one gap, what find_gaps finds in the same times."""
    rng = np.random.default_rng(0)
    ns = [1_000_000_000 + 1000 * i for i in range(8)]              # burst: 1 us apart
    for _ in range(1000):
        ns.append(ns[-1] + int(rng.normal(10e6, 0.5e6)))           # 100 Hz with jitter
    ns.append(ns[-1] + 60_000_000)                                 # a stall
    for _ in range(100):
        ns.append(ns[-1] + 10_000_000)
    g = ArrivalGaps(3.0)
    for t in ns:
        g.arrive(t)
    assert g.count == 1 and abs(g.longest_s - 0.06) < 1e-9
    _, expected = find_gaps((np.array(ns) - ns[0]) * 1e-9, 3.0)
    assert [round(x.length_s, 9) for x in g.gaps()] == [round(x.length_s, 9) for x in expected]
    assert g.text() == '1 (longest 0.060 s)'
    g.reset()
    assert g.count == 0 and g.text() == '0 (longest 0.000 s)'

def test_a_good_bag_passes(tmp_path):
    res = check_bag(bag(tmp_path))
    assert res.passed, res.problems


@pytest.mark.parametrize('kw, expect', [
    (dict(drop=(1.0, 2.0)), '/human/right_hand: 1 tracking gap(s) longer than 0.5 s'),
    (dict(hand_hz=15.0), '/human/right_hand: 15.0 Hz, expected 30 Hz'),
    (dict(state_hz=50.0), '/pam/state: 50.0 Hz, expected 100 Hz'),
    (dict(muscles=MUSCLES[:-1]), f'/pam/state: no pressure for 1 muscle(s): {MUSCLES[-1]}'),
    (dict(nan_at=7), '/pam/state: 1 message(s) with a pressure not finite (first: message 7'),
    (dict(duration=0.5), 'duration 0.49 s outside [1, 120] s'),
])
def test_each_problem_is_one_line(tmp_path, kw, expect):
    res = check_bag(bag(tmp_path, **kw))
    assert not res.passed
    assert any(p.startswith(expect) for p in res.problems), res.problems
    assert all('\n' not in p for p in res.problems)


def test_expected_rates_and_missing_topics(tmp_path):
    path = bag(tmp_path)
    res = check_bag(path, CheckRules().with_rates({'/human/tracking': 30.0}))
    assert res.problems == ['/human/tracking: missing (expected at 30 Hz)']
    res = check_bag(path, CheckRules().with_rates({'/human/right_hand': 60.0}))
    assert res.problems == ['/human/right_hand: 30.0 Hz, expected 60 Hz (at least 48.0 Hz)']
    assert parse_rate('human/right_hand=30') == ('/human/right_hand', 30.0)
    for bad in ('x', '/a=', '/a=-1', '=3', '/a=nan'):
        with pytest.raises(ValueError):
            parse_rate(bad)


def test_unreadable_and_damaged_bags(tmp_path):
    missing = check_bag(tmp_path / 'nope')
    assert missing.problems == [f'unreadable: {tmp_path / "nope"}: no such bag']
    path = bag(tmp_path, duration=20.0)
    mcap = next(path.glob('*.mcap'))
    data = mcap.read_bytes()
    mcap.write_bytes(data[:int(len(data) * 0.6)])        # a killed recorder: cut off
    res = check_bag(path)
    assert res.problems[0].startswith('damaged: read only up to its last complete chunk')
    assert res.info is not None and res.info.recovered
    mcap.write_bytes(b'\x89MCAP0\r\n' + bytes(200))      # garbage after the magic
    (path / 'metadata.yaml').write_text('not: [yaml')
    res = check_bag(path)
    assert len(res.problems) == 1 and res.problems[0].startswith('unreadable: ')


def test_cli_info_and_check(tmp_path, capsys):
    good, gap = bag(tmp_path, 'good'), bag(tmp_path, 'gap', drop=(1.0, 2.0))
    assert main(['bags', 'info', str(good)]) == 0
    out = capsys.readouterr().out
    assert '/pam/state' in out and '100.00 Hz' in out and 'participant: P01' in out
    assert main(['bags', 'check', str(good)]) == 0
    assert capsys.readouterr().out.strip() == '1 of 1 bag(s) passed'
    assert main(['bags', 'check', str(tmp_path)]) == 1
    lines = capsys.readouterr().out.strip().splitlines()
    assert any(line.startswith(f'{gap}: /human/right_hand: 1 tracking gap(s)') for line in lines)
    assert not any(line.startswith(f'{good}:') for line in lines)
    assert lines[-1] == '1 of 2 bag(s) passed'
    assert main(['bags', 'check', str(good), '--expect-rate', '/pam/reference=20']) == 1
    assert '/pam/reference: 10.0 Hz, expected 20 Hz' in capsys.readouterr().out
    assert main(['bags', 'check', str(good), '--expect-rate', 'oops']) == 2
    assert 'TOPIC=HZ' in capsys.readouterr().err
    assert main(['bags', 'info', str(tmp_path / 'none')]) == 2
    assert capsys.readouterr().err.strip() == f'bip-ros: error: {tmp_path / "none"}: no such bag'
