"""bip_ros.graph.analysis: the handshake summary from recorded streams, without rclpy."""
from __future__ import annotations

import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from bip_ros.graph.analysis import active_spans, commits, predicted_at, summarize
from bip_ros.graph.monitor import Series


class FakeStreams:
    """The attributes of a Monitor that the analysis reads, filled by hand."""

    def __init__(self) -> None:
        self.lock = threading.RLock()
        self.hand, self.phase, self.traj = Series(), Series(), Series()
        self.reference, self.state, self.active = Series(), Series(), Series()
        self.latency: list[float] = []
        self.diag: dict[str, dict[str, str]] = {}
        self.names: list[str] | None = ['m0', 'm1']


@pytest.fixture
def streams() -> FakeStreams:
    s = FakeStreams()
    t = 100.0 + np.arange(301) / 30.0                      # 10 s of hand at 30 Hz
    s.hand.rx, s.hand.t = list(t), list(t)
    s.hand.v = [(0.1, 0.2, 0.3)] * len(t)
    ts = 100.0 + np.arange(1001) / 100.0                   # state at 100 Hz, reference at 10 Hz
    s.state.rx, s.state.t = list(ts), list(ts)
    s.state.v = [np.array([1000.0, 2000.0 + 10.0])] * len(ts)
    tr = 100.0 + np.arange(101) / 10.0
    s.reference.rx, s.reference.t = list(tr), list(tr)
    s.reference.v = [np.array([1000.0, 2000.0])] * len(tr)
    # one trajectory at 101 s, constant pressures, valid for 20 s
    s.traj.rx, s.traj.t = [101.0], [101.0]
    s.traj.v = [(np.array([0.0, 20.0]), np.array([[1000.0, 2010.0], [1000.0, 2010.0]]))]
    s.active.rx, s.active.v = [100.5, 108.0], [True, False]
    s.phase.rx, s.phase.v = [101.0, 105.0], [(0.1, 0.2, 0.01, 0.0), (0.9, 0.1, 0.01, 0.0)]
    s.latency = [0.001, 0.002, 0.003]
    s.diag = {'pam_driver: control loop': {'rate_hz': '500.0', 'period_p50_ms': '2.0'}}
    return s


def test_commits_one_entry_per_commit_in_order_within_the_window(streams):
    assert commits(streams) == [] and summarize(streams, 100.0, 110.0)['committed'] == []
    names = ['handshake', 'fist_bump']
    seq = [None, None, 'fist_bump', 'fist_bump', None, 'handshake', None, 'fist_bump']
    streams.interaction = Series(rx=[100.0 + k for k in range(len(seq))], t=[],
                                 v=[(names, np.array([0.5, 0.5]), c) for c in seq])
    assert commits(streams) == ['fist_bump', 'handshake', 'fist_bump']
    assert commits(streams, 103.0, 106.0) == ['handshake']   # a commit held over is not counted
    assert summarize(streams, 100.0, 110.0)['committed'] == ['fist_bump', 'handshake',
                                                              'fist_bump']


def test_summary_numbers(streams):
    s = summarize(streams, 100.0, 110.0)
    assert s['rate_hand_hz'] == pytest.approx(30.0)
    assert s['rate_state_hz'] == pytest.approx(100.0)
    assert s['rate_reference_hz'] == pytest.approx(10.0)
    assert s['driver_rate_hz'] == 500.0 and 'driver_period_p99_ms' not in s
    assert s['final_phase'] == 0.9 and s['max_phase'] == 0.9
    assert s['interactions'] == 1 and s['n_trajectories'] == 1
    assert s['latency_ms_p50'] == pytest.approx(2.0)
    assert s['tracking_rmse_pa'] == pytest.approx(10.0 / np.sqrt(2))
    assert s['tracking_max_pa'] == pytest.approx(10.0)
    assert s['prediction_rmse_pa'] == pytest.approx(0.0, abs=1e-9)   # measured == predicted
    assert s['prediction_samples'] > 0


def test_predicted_and_spans(streams):
    pred = predicted_at(streams, np.array([100.0, 102.0]))
    assert np.isnan(pred[0]).all()                          # before the first trajectory
    np.testing.assert_allclose(pred[1], [1000.0, 2010.0])
    assert active_spans(streams, 110.0) == [(100.5, 108.0)]
    streams.active.rx.append(109.0)
    streams.active.v.append(True)
    assert active_spans(streams, 110.0)[-1] == (109.0, 110.0)


def test_analysis_plots_and_processes_do_not_import_rclpy():
    code = ('import sys, bip_ros.graph.analysis, bip_ros.graph.plots, bip_ros.graph.processes, '
            'bip_ros.graph.monitor; sys.exit(int("rclpy" in sys.modules))')
    root = Path(__file__).resolve().parents[2]
    result = subprocess.run([sys.executable, '-c', code], cwd=root, capture_output=True)
    assert result.returncode == 0, result.stderr.decode()


def test_plots_from_recorded_streams(streams, tmp_path):
    from bip_ros.graph.plots import plot_from_summary_monitor
    files = plot_from_summary_monitor(streams, tmp_path / 'plots')
    assert [f.name for f in files] == ['hand.png', 'phase.png', 'pressures.png']
    assert all(f.stat().st_size > 0 for f in files)


def test_in_spans_scores_from_one_second_after_each_start():
    from bip_ros.graph.analysis import ENGAGE_S, in_spans
    t = np.array([0.5, 1.0, 1.9, 2.0, 2.5, 3.0, 3.1, 6.0, 7.5])
    mask = in_spans(t, [(1.0, 3.0), (6.0, 8.0)])
    assert ENGAGE_S == 1.0
    assert mask.tolist() == [False, False, False, True, True, True, False, False, True]
    assert in_spans(t, []).tolist() == [False] * len(t)
    assert in_spans(t, [(0.0, 1.0)], skip_s=0.0).tolist()[:3] == [True, True, False]


def test_a_graph_that_did_not_start_names_the_exited_nodes_or_the_reason(tmp_path):
    from bip_ros.graph.errors import GraphError
    from bip_ros.graph.processes import Child, Graph
    g = Graph(domain_id=42, log_dir=tmp_path)
    g.require_started(True, 'unused')                       # nothing exited, ready: no error
    with pytest.raises(RuntimeError, match=rf'^graph did not start \(not up\); logs in {tmp_path}$'):
        g.require_started(False, 'not up')
    done = subprocess.Popen([sys.executable, '-c', 'pass'])
    done.wait()
    g.children['pam_driver'] = Child('pam_driver', [], done, tmp_path / 'pam_driver.log')
    with pytest.raises(GraphError, match=r'^collection graph did not start \(exited: pam_driver\)'):
        g.require_started(True, 'unused', 'collection graph', GraphError)
