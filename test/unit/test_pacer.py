"""control.loop.Pacer: a rate kept by the events themselves (bip_node's trajectory publishing)."""
from __future__ import annotations

import numpy as np
import pytest

from bip_ros.control.loop import Pacer


def _run(pacer, times):
    sent = []
    for t in times:
        if pacer.due(t):
            pacer.sent(t)
            sent.append(t)
    return np.array(sent)


def test_30_hz_events_paced_to_10_hz_send_every_third_at_once():
    times = np.arange(300) / 30.0
    sent = _run(Pacer(0.1), times)
    assert sent[0] == 0.0                                  # the first event is due at once
    np.testing.assert_allclose(np.diff(sent), 0.1, atol=1e-9)
    assert sent.size == 100


def test_jittered_events_keep_the_average_rate_and_a_minimum_gap():
    rng = np.random.default_rng(4)
    times = np.sort(np.arange(3000) / 30.0 + rng.uniform(-0.008, 0.008, 3000))
    sent = _run(Pacer(0.1), times)
    rate = (sent.size - 1) / (sent[-1] - sent[0])
    assert 9.8 <= rate <= 10.2
    assert np.min(np.diff(sent)) >= 0.05                   # no burst after a late send


def test_a_gap_restarts_the_schedule_instead_of_a_burst():
    p = Pacer(0.1)
    times = np.concatenate([np.arange(10) / 30.0, 2.0 + np.arange(30) / 30.0])
    sent = _run(p, times)
    after = sent[sent >= 2.0]
    assert after[0] == 2.0 and np.all(np.diff(after) >= 0.09)


def test_slow_events_are_all_sent_and_reset_makes_the_next_due():
    sent = _run(Pacer(0.1), np.arange(20) / 5.0)           # 5 Hz events, 10 Hz allowed
    assert sent.size == 20
    p = Pacer(0.1)
    p.sent(1.0)
    assert not p.due(1.01)
    p.reset()
    assert p.due(1.01)


@pytest.mark.parametrize('period, early', [(0.0, 0.25), (float('nan'), 0.25), (-1.0, 0.25),
                                           (0.1, 1.0), (0.1, -0.1)])
def test_bad_arguments_are_refused(period, early):
    with pytest.raises(ValueError):
        Pacer(period, early)
