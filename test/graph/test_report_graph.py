"""``bip-ros report --graph``: the BIP scenarios through one running node graph.

The graph test runs the quick protocol limited to its first 2 BIP scenarios (P01 fast and
normal) through the graph (~40 s) and checks the same analysis, figures and report come out,
with sane numbers. The round trip of the partner description sim_partner receives is checked
without ROS.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from bip_ros.sim.partner import partner_from_dict, partner_to_dict
from bip_ros.sim.protocol import bip_test_partners


def test_partner_description_round_trip():
    for partner, _ in bip_test_partners(n_trained=1, n_new=1, n_repetitions=1, pause_s=2.0):
        copy = partner_from_dict(json.loads(json.dumps(partner_to_dict(partner))))
        assert copy.params == partner.params
        assert (copy.speed, copy.mode, copy.pause_s) == (partner.speed, partner.mode,
                                                         partner.pause_s)
        assert copy.onset_time == partner.onset_time and copy.end_time == partner.end_time
        t = np.arange(300) / 30.0
        a = np.array([partner.sample(x) for x in t])
        b = np.array([copy.sample(x) for x in t])
        assert np.array_equal(a, b)
    with pytest.raises(ValueError):
        partner_from_dict({'params': {'participant': 'P01', 'config': {'bogus': 1}}})


@pytest.mark.graph
def test_report_through_graph(tmp_path):
    from bip_ros.experiment.report import build_report

    res = build_report(tmp_path, quick=True, graph={'backend': 'sim', 'limit': 2})
    s = res['summary']
    assert s['runner'] == 'graph'
    g = s['graph']
    assert g['n_interactions'] == 2 and g['limit'] == 2
    assert all(c in (0, None) for c in g['exit_codes'].values()), g['exit_codes']
    for st in g['stats']:
        assert st['hand_samples'] >= 270 and st['trajectories'] >= 25, st
        assert st['max_hand_gap_s'] < 0.5 and not st['cut_short'], st
    # figures and tables
    for f in res['figures']:
        assert f.is_file() and f.stat().st_size > 5000, f
    md = res['report'].read_text()
    assert 'Runner: the ROS node graph' in md and 'The 2 BIP/pause interactions' in md
    assert (tmp_path / 'graph' / 'model.npz').is_file()
    cells = res['table']['cells']
    for row in ('BIP (fast)', 'BIP (normal)'):
        v = cells[(row, 'All')]['values']
        assert len(v) == 1 and all(0 < x <= 1 for x in v), (row, v)
    for k in range(1, 5):                          # static: still on the core path
        assert len(cells[(f'Static ({k})', 'All')]['values']) == 2
    stats = res['stats']
    assert set(stats) == {'fast', 'normal'}
    for group in stats.values():
        for period in group.values():
            assert period['phase'].size == 1 and np.all(np.isfinite(period['phase']))
    assert stats['normal']['after']['phase'][0] > 0.8
    assert stats['normal']['before']['phase'][0] < stats['normal']['moving']['phase'][0]
    fast_v = stats['fast']['moving']['phase_velocity'][0]
    assert fast_v > stats['normal']['moving']['phase_velocity'][0] > 0
