"""The graph residual's split (graph/lag_parts.py) on synthetic streams whose parts are known,
and the streams file round trip (graph/streams.py)."""
from types import SimpleNamespace

import numpy as np
import pytest

from bip_ros.core.leadlag import fopdt_response
from bip_ros.graph.lag_parts import graph_parts
from bip_ros.graph.streams import RunStreams, load_streams, save_streams


def _p(t):
    """The prediction every trajectory agrees on: a ramp of 50 kPa from 1 s to 2 s."""
    return 150e3 + 50e3 * np.clip(np.asarray(t) - 1.0, 0.0, 1.0)


def _streams(rx_delay=0.0, seed=0, jump=0.0):
    rng = np.random.default_rng(seed)
    stamps = np.arange(0.0, 3.0, 0.1)
    times = np.arange(0.0, 2.0, 0.1)
    tv = [np.column_stack([_p(s + times) + jump * k] * 2) for k, s in enumerate(stamps)]
    ref_t = stamps + rx_delay + 0.001              # a tick right after each arrival
    ref = np.column_stack([_p(ref_t)] * 2)
    grid = np.arange(-1.0, 3.0, 0.01)
    held = np.column_stack([ref[np.clip(np.searchsorted(ref_t, grid, 'right') - 1, 0, None),
                                j] for j in range(2)])
    y = np.column_stack([fopdt_response(held[:, j:j + 1], 0.01, 0.03, 0.05)[:, 0]
                         for j in range(2)]) + rng.normal(0, 800.0, (grid.size, 2))
    return RunStreams(stamps + rx_delay, stamps, [times] * len(stamps), tv, ref_t, ref_t, ref,
                      grid, grid, y, np.array([0.0, 2.9]), np.array([True, False]),
                      ['a', 'b'])


def test_parts_of_a_chain_with_known_noise_and_no_replans():
    p = graph_parts(_streams())
    assert p['timing'] < 1.0 and p['replan'] < 1.0 and p['smoother'] < 50.0
    assert p['noise'] == pytest.approx(800.0, rel=0.15)
    assert 600.0 < p['driver'] < 1100.0             # the noise: the FOPDT explains the rest
    assert p['total'] > p['driver']                 # + the chain's lag (no lead)
    assert 50.0 < p['lag_meas_ms'] < 160.0          # dead time + tau + half the hold


def test_late_trajectories_show_as_timing():
    """Re-plans 1 kPa apart arriving 50 ms after their stamp: half of each period the
    robot follows the previous one (RMS ~ 0.7 kPa); on time: none."""
    late = graph_parts(_streams(rx_delay=0.05, jump=1e3))
    assert late['timing'] == pytest.approx(707.0, rel=0.2)
    assert late['replan'] == pytest.approx(1e3, rel=0.05)
    assert graph_parts(_streams(jump=1e3))['timing'] < 1.0


def test_streams_round_trip(tmp_path):
    s = _streams()
    ser = lambda t, v: SimpleNamespace(rx=list(t), t=list(t), v=list(v))  # noqa: E731
    mon = SimpleNamespace(
        lock=__import__('threading').RLock(), names=s.names,
        traj=SimpleNamespace(rx=list(s.traj_rx), t=list(s.traj_t),
                             v=list(zip(s.traj_times, s.traj_values))),
        reference=ser(s.ref_t, s.ref), state=ser(s.state_t, s.state),
        active=SimpleNamespace(rx=list(s.active_rx), v=list(s.active)))
    back = load_streams(save_streams(mon, tmp_path / 's.npz'))
    assert back.names == s.names and len(back.traj_values) == len(s.traj_values)
    np.testing.assert_array_equal(back.state, s.state)
    np.testing.assert_array_equal(back.traj_values[3], s.traj_values[3])
    assert graph_parts(back) == pytest.approx(graph_parts(s), nan_ok=True)
