"""GuardedInput / InputSet / DropLog without ROS: a fake node (logger, create_subscription)
and a fake clock. Flood guard, every validation reason, throttled warnings with exact counts,
delivery order, and the one set of input counts."""
from __future__ import annotations

import pytest

from bip_ros.control.validation import ValidationError
from bip_ros.ros.inputs import DropLog, GuardedInput, InputSet, accept, bool_data


class FakeLogger:
    def __init__(self):
        self.warnings: list[str] = []

    def warning(self, text: str) -> None:
        self.warnings.append(text)


class FakeNode:
    def __init__(self):
        self.logger = FakeLogger()
        self.subscriptions: list[tuple] = []

    def get_logger(self):
        return self.logger

    def create_subscription(self, msg_type, topic, callback, qos, **kwargs):
        sub = ('sub', msg_type, topic, callback, qos, kwargs)
        self.subscriptions.append(sub)
        return sub


class Clock:
    def __init__(self, t: float = 100.0):
        self.t = t

    def __call__(self) -> float:
        return self.t


REASONS = ('type', 'shape', 'length', 'nonfinite', 'range', 'duplicate', 'unknown', 'missing',
           'future', 'stale', 'out_of_order', 'frame', 'time')


def check(msg):
    """A validator: ``('bad', reason)`` raises with that reason, anything else doubles."""
    if isinstance(msg, tuple):
        raise ValidationError(msg[1], f'bad message ({msg[1]})')
    return 2 * msg


def make(max_rate_hz=None, burst=1, period_s=2.0, topic='/t'):
    node, clock, got = FakeNode(), Clock(), []
    drops = DropLog(node, period_s)
    gi = GuardedInput(topic, check, got.append, drops, max_rate_hz=max_rate_hz, burst=burst,
                      clock=clock)
    return gi, node, clock, got, drops


def test_valid_messages_are_delivered_validated_and_in_order():
    gi, node, _, got, drops = make()
    results = [gi(k) for k in range(5)]
    assert results == [True] * 5
    assert got == [0, 2, 4, 6, 8]
    assert (gi.received, gi.accepted, drops.total) == (5, 5, 0)
    assert node.logger.warnings == []


def test_drops_do_not_reorder_or_skip_the_good_messages():
    gi, _, _, got, drops = make()
    stream = [1, ('bad', 'range'), 2, 3, ('bad', 'nonfinite'), ('bad', 'range'), 4]
    assert [gi(m) for m in stream] == [True, False, True, True, False, False, True]
    assert got == [2, 4, 6, 8]
    assert drops.counts == {'/t:range': 2, '/t:nonfinite': 1}
    assert (gi.received, gi.accepted) == (7, 4)


@pytest.mark.parametrize('reason', REASONS)
def test_each_validation_reason_is_dropped_and_counted_under_topic_and_reason(reason):
    gi, node, _, got, drops = make()
    assert gi(('bad', reason)) is False
    assert gi(('bad', reason)) is False
    assert got == []
    assert drops.counts == {f'/t:{reason}': 2}
    assert drops.values() == {f'drops /t:{reason}': 2, 'drops total': 2}
    assert len(node.logger.warnings) == 1
    assert node.logger.warnings[0] == f'dropped /t ({reason}): bad message ({reason})'


def test_flood_guard_cuts_to_the_burst_then_the_rate():
    gi, node, clock, got, drops = make(max_rate_hz=10.0, burst=3)
    assert [gi(k) for k in range(10)] == [True] * 3 + [False] * 7
    assert got == [0, 2, 4]
    assert drops.counts == {'/t:flood': 7}
    clock.t += 0.15                         # 1.5 tokens back at 10 Hz: one more message
    assert [gi(k) for k in (10, 11)] == [True, False]
    assert got[-1] == 20
    assert (gi.received, gi.accepted, gi.guard.allowed, gi.guard.dropped) == (12, 4, 4, 8)
    assert drops.counts == {'/t:flood': 8}
    assert node.logger.warnings == ['dropped /t (flood): above 10 messages/s']


def test_flood_is_checked_before_validation():
    gi, _, _, got, drops = make(max_rate_hz=1.0, burst=1)
    assert gi(1) is True
    assert gi(('bad', 'range')) is False       # refused by the guard, not validated
    assert drops.counts == {'/t:flood': 1}


def test_without_a_guard_nothing_is_a_flood():
    gi, _, _, got, drops = make(max_rate_hz=None)
    for k in range(10_000):
        gi(k)
    assert gi.guard is None and gi.accepted == 10_000 and drops.total == 0


def test_warnings_are_throttled_per_reason_and_period_with_exact_counts():
    gi, node, clock, _, drops = make(period_s=2.0)
    w = node.logger.warnings
    for dt in (0.0, 0.5, 1.0, 1.5):
        clock.t = 100.0 + dt
        gi(('bad', 'range'))
    assert w == ['dropped /t (range): bad message (range)']
    clock.t = 100.7
    gi(('bad', 'stale'))                         # another reason: its own first warning
    assert len(w) == 2 and w[1] == 'dropped /t (stale): bad message (stale)'
    clock.t = 101.99
    gi(('bad', 'range'))                         # still inside the range period
    assert len(w) == 2
    clock.t = 102.0
    gi(('bad', 'range'))                         # period over: one line with the count
    assert w[2] == 'dropped /t (range): bad message (range) [5 since last report]'
    clock.t = 102.5
    gi(('bad', 'range'))
    assert len(w) == 3
    assert drops.counts == {'/t:range': 7, '/t:stale': 1}
    assert drops.total == 8 and gi.received == 8 and gi.accepted == 0


def test_other_exceptions_propagate_and_are_not_counted_as_drops():
    node, got = FakeNode(), []

    def broken(msg):
        raise RuntimeError('a bug')
    gi = GuardedInput('/t', broken, got.append, DropLog(node), clock=Clock())
    with pytest.raises(RuntimeError):
        gi(1)
    assert (gi.received, gi.accepted, got) == (1, 0, [])
    assert node.logger.warnings == []


def test_input_set_reports_one_set_of_keys_and_subscribes():
    node = FakeNode()
    inputs = InputSet(node)
    got_a, got_b = [], []
    a = inputs.subscribe('MsgA', '/a', 'qos-a', validate=check, deliver=got_a.append,
                         max_rate_hz=5.0, burst=3, clock=Clock(), raw=True)
    b = inputs.add('/b', accept, got_b.append, clock=Clock())
    assert node.subscriptions == [('sub', 'MsgA', '/a', a, 'qos-a', {'raw': True})]
    assert a.subscription is node.subscriptions[0]
    for m in (1, ('bad', 'range'), 2, 3):          # 3: over the burst of 3
        a(m)
    b('x')
    inputs.drops.drop('loop', 'exception', 'not an input', 0.0)
    assert got_a == [2, 4] and got_b == ['x']
    assert inputs.values() == {
        'received /a': 4, 'accepted /a': 2, 'received /b': 1, 'accepted /b': 1,
        'drops /a:flood': 1, 'drops /a:range': 1, 'drops loop:exception': 1, 'drops total': 3}
    assert (inputs.received('/a'), inputs.accepted('/a'), inputs.accepted('/none')) == (4, 2, 0)


def test_an_input_added_again_keeps_its_counts():
    node = FakeNode()
    inputs = InputSet(node)
    first = inputs.add('/h', check, lambda v: None, clock=Clock())
    first(1)
    first(('bad', 'range'))
    second = inputs.add('/h', check, lambda v: None, max_rate_hz=1.0, clock=Clock())
    second(2)
    assert (second.received, second.accepted) == (3, 2)
    assert inputs.values()['received /h'] == 3 and inputs.values()['drops total'] == 1


def test_given_drop_log_is_shared():
    node = FakeNode()
    drops = DropLog(node)
    inputs = InputSet(node, drops)
    assert inputs.drops is drops


def test_bool_data_and_accept():
    class Msg:
        data = 1
    assert bool_data(Msg()) is True
    m = object()
    assert accept(m) is m
