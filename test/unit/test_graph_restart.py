"""``bip-ros report --graph`` after a latched e-stop (bip_ros.graph.report_graph): the scenario
whose window saw the latch runs again on a fresh graph, at most ``max_restarts`` times, and
each restart is recorded. Fakes stand in for the graph, the monitor and the scenario runner
(no ROS)."""
from __future__ import annotations

import threading
from pathlib import Path

import pytest

from bip_ros.graph import handshake, report_graph
from bip_ros.graph.handshake import RunOptions
from bip_ros.graph.report_graph import EstopLatched, ScenarioTiming, estop_latched


class FakeMonitor:
    def __init__(self, diag=None) -> None:
        self.lock = threading.RLock()
        self.diag = diag or {}
        self.closed = False

    def wait_for(self, cond, timeout_s):
        return True

    def close(self) -> None:
        self.closed = True


class FakeGraph:
    def __init__(self, n: int, log_dir) -> None:
        self.domain_id, self.children, self.log_dir = 100 + n, {'pam_driver': None}, log_dir
        self.stopped = 0

    def stop(self):
        self.stopped += 1
        return {'pam_driver': 0}


class FakeClients:
    def __init__(self, mon) -> None:
        pass

    def destroy(self) -> None:
        pass


def test_estop_latched_reads_the_drivers_safety_diagnostics():
    assert estop_latched(FakeMonitor()) is None
    assert estop_latched(FakeMonitor({'pam_driver: safety': {'state': 'ok'}})) is None
    mon = FakeMonitor({'pam_driver: safety': {'state': 'estop', 'faults': 'plant check'}})
    assert estop_latched(mon) == 'plant check'
    assert estop_latched(FakeMonitor({'pam_driver: safety': {'state': 'estop',
                                                            'faults': ''}})) == 'e-stop latched'


@pytest.fixture
def fake_graph(monkeypatch, tmp_path):
    """start_graph and the scenario runner replaced; ``latch_at``: the scenario runs (counted
    over all graphs) that find the e-stop latched."""
    graphs, runs, latch_at = [], [], set()

    def start_graph(opts):
        g = FakeGraph(len(graphs), opts.log_dir)
        graphs.append(g)
        return g, FakeMonitor()

    def one_scenario(g, mon, cl, text_at, duration_s, rest, names, timing, convert, tag,
                     label, say):
        runs.append((graphs.index(g), label))
        if len(runs) in latch_at:
            raise EstopLatched('plant check: measured pressure outside the plant model')
        return f'value {label}', {'attempts': 1}

    monkeypatch.setattr(handshake, 'start_graph', start_graph)
    monkeypatch.setattr(report_graph, '_Clients', FakeClients)
    monkeypatch.setattr(report_graph, '_one_scenario', one_scenario)
    monkeypatch.setattr(report_graph.time, 'sleep', lambda s: None)
    return graphs, runs, latch_at, RunOptions(log_dir=str(tmp_path / 'logs'))


def _run(opts, n=4, **timing):
    lines = []
    res = report_graph.run_scenarios(opts, [({}, f's{k}') for k in range(n)], 0.1, [0.0],
                                     ['m'], None, ScenarioTiming(**timing), log=lines.append)
    return res, lines


def test_a_latched_estop_reruns_the_scenario_on_a_fresh_graph(fake_graph):
    graphs, runs, latch_at, opts = fake_graph
    latch_at.add(3)                                   # the third run: scenario 3 (s2)
    res, lines = _run(opts)
    assert [label for _, label in runs] == ['1 (s0)', '2 (s1)', '3 (s2)', '3 (s2)', '4 (s3)']
    assert [g for g, _ in runs] == [0, 0, 0, 1, 1]
    assert res.values == ['value 1 (s0)', 'value 2 (s1)', 'value 3 (s2)', 'value 4 (s3)']
    assert len(graphs) == 2 and graphs[0].stopped == 1 and graphs[1].stopped == 1
    assert Path(graphs[1].log_dir) == Path(opts.log_dir) / 'restart1'
    (r,) = res.info['restarts']
    assert r['interaction'] == 3 and r['label'] == 's2' and 'plant check' in r['faults']
    assert r['log_dir'] == opts.log_dir
    assert res.info['domain_id'] == graphs[1].domain_id and res.info['n_interactions'] == 4
    assert res.info['exit_codes'] == {'pam_driver (before restart 1)': 0, 'pam_driver': 0}
    assert any('restart 1 of at most 2' in ln for ln in lines)


def test_restarts_are_bounded(fake_graph):
    graphs, runs, latch_at, opts = fake_graph
    latch_at.update({2, 3, 4})                        # s1 latches on every graph
    with pytest.raises(RuntimeError, match=r'interaction 2 \(s1\).*after 2 restart'):
        _run(opts, max_restarts=2)
    assert len(graphs) == 3 and all(g.stopped == 1 for g in graphs)


def test_no_latch_no_restart(fake_graph):
    graphs, runs, latch_at, opts = fake_graph
    res, _ = _run(opts, n=3)
    assert len(graphs) == 1 and res.info['restarts'] == [] and len(runs) == 3


def test_the_report_says_which_interaction_ran_again():
    from bip_ros.experiment.markdown import _graph_markdown
    gi = {'stats': [{'wall_s': 12.0, 'max_hand_gap_s': 0.05, 'start_delay_s': 0.002}],
          'n_interactions': 1, 'n_scenarios': 1, 'exit_codes': {'pam_driver': 0},
          'nodes': ['pam_driver'], 'backend': 'sim', 'domain_id': 7, 'startup_s': 6.0,
          'elapsed_s': 20.0}
    assert 'Restarted' not in _graph_markdown(gi)[0] and 'clean' in _graph_markdown(gi)[0]
    gi['restarts'] = [{'interaction': 39, 'label': 'P05 none rep 1', 'faults': 'plant check'}]
    text = _graph_markdown(gi)[0]
    assert 'Restarted 1 time(s)' in text and 'interaction 39 (P05 none rep 1)' in text
    assert 'plant check' in text
