"""``bip-ros report --graph``'s side without ROS: what bip_node is told (the core path's
settings, one set of values) and how a monitored window becomes a ``Recording`` and a
``PolicyHistory`` (rows timed as the core path times them)."""
from __future__ import annotations

import numpy as np
import pytest

from bip_ros.core.interaction import InteractionConfig
from bip_ros.experiment.graph_runner import bip_node_params, window_to_recording
from bip_ros.experiment.run import core_policy_config
from bip_ros.graph.report_graph import GraphWindow
from bip_ros.params import node_spec
from bip_ros.sim.closed_loop import REPORT_INTERACTION

T0, DURATION = 1000.0, 2.0
NAMES = ['m0', 'm1']


def _node_values(q: float) -> dict:
    """bip_node's parameter values under the runner's overrides (spec defaults elsewhere)."""
    spec = node_spec('bip_node')
    over = bip_node_params(q)
    unknown = set(over) - {p.name for p in spec.params}
    assert not unknown, f'bip_node has no parameters {sorted(unknown)}'
    return {**{p.name: p.default for p in spec.params}, **over}


@pytest.mark.parametrize('q', [2.5e-4, 1e-3])
def test_bip_node_runs_the_core_policy_settings(q):
    v, cfg = _node_values(q), core_policy_config(q)
    assert InteractionConfig.from_mapping(v) == REPORT_INTERACTION == cfg.interaction
    assert v['publish_rate_hz'] == cfg.replan_hz
    assert v['trajectory_dt'] == cfg.trajectory_step_s
    assert v['lookahead_s'] == cfg.lookahead_s
    assert v['feasible_trajectory'] == cfg.feasible
    assert not v['publish_on_observation']
    f = cfg.filter
    assert v['phase_accel_noise'] == f.phase_accel_noise == q
    assert v['measurement_noise_scale'] == f.measurement_noise_scale
    assert v['stillness_false_alarm'] == f.stillness_false_alarm
    assert v['max_trajectory_points'] == f.max_rollout_samples
    assert v['filter'] == 'ekf'          # BipPolicy runs the EKF


def test_filter_overrides_reach_the_core_filter_only():
    """A benchmark's FilterConfig fields reach the core path's filter on top of the report's
    own; the graph path refuses them (its bip_node takes parameters, not a config)."""
    from bip_ros.experiment.run import run_experiment
    from bip_ros.experiment.settings import QUICK
    base = core_policy_config(1e-3).filter
    cfg = core_policy_config(1e-3, filter_overrides={'onset_tempo': not base.onset_tempo,
                                                     'max_rollout_samples': 50}).filter
    assert cfg.onset_tempo is (not base.onset_tempo) and cfg.max_rollout_samples == 50
    assert cfg.phase_accel_noise == base.phase_accel_noise == 1e-3
    assert core_policy_config(1e-3, filter_overrides={}).filter == base
    with pytest.raises(ValueError, match='core path only'):
        run_experiment(QUICK, 0, None, graph={'backend': 'sim'},
                       filter_overrides={'onset_tempo': False})


def _window(phase_lead_s: float = 0.002, active=None) -> GraphWindow:
    """A window whose hand moves linearly, each hand sample followed by a phase row stamped
    with it (as bip_node does) that the monitor receives ``phase_lead_s`` before the hand
    sample itself (a receive order load can give); a trajectory every third sample."""
    rng = np.random.default_rng(3)
    stamps = T0 + np.arange(-0.5, DURATION + 0.3, 1 / 30) + rng.uniform(-3e-3, 3e-3, 84)
    hand_rx = stamps + 0.010
    hand = np.column_stack([0.1 * (stamps - T0), np.zeros_like(stamps), np.ones_like(stamps)])
    t_call = T0 + 0.004
    ph = stamps[(stamps >= t_call) & (stamps <= T0 + DURATION)]
    phase_v = np.column_stack([0.2 * (ph - T0), np.full_like(ph, 0.2), ph - T0,
                               np.full_like(ph, 0.01)])
    traj = [(s, s + 0.012, np.arange(3) * 0.1, np.full((3, 2), 1e5 + s - T0))
            for s in ph[::3]]
    ref_t = T0 + np.arange(0, DURATION, 0.1)
    st_t = T0 + np.arange(-0.05, DURATION + 0.05, 0.01)
    return GraphWindow(
        T0, t_call, DURATION, NAMES, stamps, hand_rx, hand, ref_t, np.zeros((ref_t.size, 2)),
        st_t, np.zeros((st_t.size, 2)), ph + 0.010 - phase_lead_s, phase_v, traj,
        active if active is not None else [(t_call + 0.001, True)], ph)


def test_phase_rows_are_timed_by_their_stamps():
    w = _window()
    rec, hist, stats = window_to_recording(w, {'participant': 'P01'})
    np.testing.assert_allclose(hist.t, w.phase_t - T0, atol=1e-12)
    assert stats['phase_rx_misplaced'] == w.phase_t.size   # every row came before its hand
    for t in (0.5, 1.0, 1.9):              # the state after the last sample at or before t
        k = int(np.flatnonzero(w.phase_t - T0 <= t)[-1])
        assert hist.at(t)['phase'] == pytest.approx(0.2 * (w.phase_t[k] - T0), abs=1e-12)


def test_receive_order_does_not_move_the_rows():
    (_, early, s_early), (_, late, s_late), (_, in_order, s_in_order) = (
        window_to_recording(_window(lead), {}) for lead in (0.002, -0.045, -0.01))
    assert early.t == late.t == in_order.t
    assert early.phase == late.phase
    # received after the next hand sample (a lagging node) / just after its own
    assert s_late['phase_rx_misplaced'] == len(late.t) and s_in_order['phase_rx_misplaced'] == 0


def test_each_trajectory_takes_the_phase_of_its_own_observation():
    w = _window()
    _, hist, stats = window_to_recording(w, {})
    assert stats['trajectories'] == len(w.trajectories) == len(hist.steps)
    for (stamp, _rx, _times, _pos), step in zip(w.trajectories, hist.steps):
        assert step.t == pytest.approx(stamp - T0)
        assert step.phase == pytest.approx(0.2 * (stamp - T0), abs=1e-12)
        assert step.n_samples == int(np.sum((w.hand_t >= T0) & (w.hand_t <= stamp + 1e-6)))


def test_recording_on_the_core_grid():
    w = _window()
    rec, _, stats = window_to_recording(w, {'participant': 'P01'})
    grid = np.arange(int(round(DURATION * 30))) / 30
    np.testing.assert_allclose(rec.hand_t, grid)
    np.testing.assert_allclose(rec.hand[:, 0], 0.1 * grid, atol=1e-9)   # linear hand
    assert rec.info == {'participant': 'P01', 'runner': 'graph'}
    assert not stats['cut_short']
    assert stats['hand_samples'] == int(np.sum((w.hand_t >= T0) & (w.hand_t <= T0 + DURATION)))


def test_an_interaction_ended_inside_the_window_is_cut_short():
    w = _window(active=[(T0 + 0.005, True), (T0 + 1.0, False)])
    assert window_to_recording(w, {})[2]['cut_short']


def test_too_little_data_is_an_error():
    w = _window()
    short = GraphWindow(*[getattr(w, f) for f in ('t0', 't_call', 'duration_s', 'names')],
                        w.hand_t[:1], w.hand_rx[:1], w.hand_v[:1], w.reference_t,
                        w.reference_v, w.state_t, w.state_v, w.phase_rx, w.phase_v,
                        w.trajectories, w.active, w.phase_t)
    with pytest.raises(RuntimeError, match='too little data'):
        window_to_recording(short, {})
