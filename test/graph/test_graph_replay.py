"""The graph driven by a replayed bundled test bag: the phase reaches ~1 by the end."""
from __future__ import annotations

import time

import pytest

from bip_ros import paths
from bip_ros.graph.analysis import summarize
from bip_ros.graph.handshake import RunOptions, start_graph
from bip_ros.io.bags import find_bags

pytestmark = pytest.mark.graph


def test_replayed_test_bag_reaches_the_end(tmp_path):
    bag = [b for b in find_bags(paths.default_bags_dir()) if 'fast' in b.name][0]
    g, mon = start_graph(RunOptions(replay=str(bag), log_dir=str(tmp_path / 'logs'),
                                    per_observation=True))
    try:
        t0 = time.time()
        # the bag lasts 10 s; the replayer then reports tracking lost (interaction ends)
        assert mon.wait_for(lambda m: len(m.hand.rx) >= 295, 20)
        time.sleep(1.0)
        s = summarize(mon, t0, time.time())
    finally:
        mon.close()
        exits = g.stop()
    print('\nreplay:', {k: round(v, 3) if isinstance(v, float) else v for k, v in s.items()})
    assert s['n_trajectories'] > 50
    assert s['max_phase'] >= 0.95   # measured 1.0 (offline replay: 1.0)
    assert s['latency_ms_p50'] < 50
    assert all(c == 0 for c in exits.values()), str(exits)
    assert g.group_members() == []
