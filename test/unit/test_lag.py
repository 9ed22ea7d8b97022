"""Measuring and identifying the control lag (core/lag.py, core/leadlag.py, sim/lag_id.py)."""
import numpy as np
import pytest

from bip_ros.core.lag import Trajectory, lag_stats, predicted_at, xcorr_lag
from bip_ros.core.leadlag import LagModel, fopdt_response, identify, lead, sample_led


def _ramp(t, t0=1.0, dur=1.0, lo=1.5e5, hi=2.5e5):
    return lo + (hi - lo) * np.clip((t - t0) / dur, 0, 1)


@pytest.mark.parametrize('shift', [0.0, 0.047, 0.12])
def test_xcorr_recovers_a_known_shift(shift):
    t = np.arange(0, 5, 0.01)
    pred = _ramp(t)
    meas = _ramp(t - shift) + np.random.default_rng(0).normal(0, 800, t.size)
    lag, corr = xcorr_lag(t, pred, meas, (0.5, 2.6))
    assert lag == pytest.approx(shift, abs=0.01)
    assert corr > 0.99


def test_lag_stats_reports_moving_muscles_and_rmse():
    t = np.arange(0, 5, 0.01)
    pred = np.column_stack([_ramp(t), np.full(t.size, 1e5)])
    meas = np.column_stack([_ramp(t - 0.1), np.full(t.size, 1e5)])
    st = lag_stats([Trajectory(0.0, t, pred)], t, meas, (0.0, 5.0))
    assert st.moving.tolist() == [True, False]
    assert st.lag_s[0] == pytest.approx(0.1, abs=0.01)
    assert st.rmse_pa > 0
    np.testing.assert_allclose(predicted_at([Trajectory(0.0, t, pred)], t, 2), pred)


def test_identify_recovers_fopdt():
    dt = 0.01
    t = np.arange(0, 6, dt)
    u = np.column_stack([_ramp(t, 1.0, 0.5), _ramp(t, 2.0, 1.5, 1e5, 3e5)])
    y = np.column_stack([fopdt_response(u[:, :1], dt, 0.04, 0.08),
                         fopdt_response(u[:, 1:], dt, 0.02, 0.12)])
    lm = identify([(t, u, t, y)], 2)
    np.testing.assert_allclose(lm.dead_time_s, [0.04, 0.02], atol=0.011)
    np.testing.assert_allclose(lm.tau_s, [0.08, 0.12], atol=0.011)


def test_lead_shifts_each_muscle():
    t = np.arange(0, 3, 0.1)
    v = np.column_stack([t, 2 * t])
    out = lead(t, v, np.array([0.2, 0.0]))
    np.testing.assert_allclose(out[:-2, 0], t[:-2] + 0.2)
    np.testing.assert_allclose(out[:, 1], 2 * t)
    np.testing.assert_allclose(sample_led(t, v, 1.0, np.array([0.2, 0.0])), [1.2, 2.0])


def test_model_round_trip_with_and_without_control_lag(tmp_path):
    from bip_ros import paths
    from bip_ros.core.model import BipModel, ModelError
    m = BipModel.load(paths.default_model_path())
    assert m.lag is None                        # the shipped model: none (old files load)
    n = len(m.controlled_idx)
    m.control_lag = LagModel(np.full(n, 0.03), np.full(n, 0.06), 'test').to_dict()
    back = BipModel.load(m.save(tmp_path / 'm.npz'))
    np.testing.assert_allclose(back.lag.lead_s, 0.09)
    m.control_lag = LagModel(np.zeros(2), np.zeros(2)).to_dict()
    with pytest.raises(ModelError):
        m.validate()


def test_plant_identification_matches_the_measured_chain():
    """The default (no lag in the model) is identified on the plant model: its lead lies
    between the plant's own dead time and dead time + largest tau + a reference period."""
    from bip_ros.sim.lag_id import identify_from_plant
    from bip_ros.sim.plant import PlantParams
    p = PlantParams.load()
    lm = identify_from_plant()
    assert np.all(lm.lead_s >= p.dead_time_s)
    assert np.all(lm.lead_s <= p.dead_time_s + max(p.tau_s) + 0.1)


def test_compensation_reduces_the_closed_loop_lag():
    from bip_ros import paths
    from bip_ros.core.model import BipModel
    from bip_ros.experiment.lag import measure, summarize_runs
    from bip_ros.sim.protocol import Simulator
    model = BipModel.load(paths.default_model_path())
    sim = Simulator.load(0)
    off = summarize_runs(measure(model, sim, False, n_new=1, speeds=('normal',)))['normal']
    on = summarize_runs(measure(model, sim, True, n_new=1, speeds=('normal',)))['normal']
    assert on['lag_s'] < 0.7 * off['lag_s']
    assert on['rmse_pa'] < off['rmse_pa']


def test_identify_lag_command_stores_the_lag_in_the_model(tmp_path):
    from bip_ros import paths
    from bip_ros.cli.main import main
    from bip_ros.core.model import BipModel
    out = tmp_path / 'm.npz'
    assert main(['identify-lag', str(paths.default_model_path()), '--out', str(out)]) == 0
    lag = BipModel.load(out).lag
    assert lag is not None and lag.n == 27 and np.all(lag.lead_s > 0)
    assert main(['identify-lag', str(out), str(tmp_path / 'nothing')]) == 2


def test_lag_stats_rmse_against_the_true_pressure_leaves_out_the_noise():
    t = np.arange(0, 5, 0.01)
    pred = np.column_stack([_ramp(t), np.full(t.size, 1e5)])
    true = np.column_stack([_ramp(t - 0.05), np.full(t.size, 1e5)])
    noise = np.random.default_rng(1).normal(0, 2000, true.shape)
    st = lag_stats([Trajectory(0.0, t, pred)], t, true + noise, (0.0, 5.0), truth=true)
    exact = float(np.sqrt(np.mean((true - pred) ** 2)))
    assert st.rmse_true_pa == pytest.approx(exact, rel=1e-9)
    assert st.rmse_pa == pytest.approx(np.hypot(exact, 2000), rel=0.05)
    assert np.isnan(lag_stats([Trajectory(0.0, t, pred)], t, true, (0.0, 5.0)).rmse_true_pa)


def test_run_interactions_reports_the_true_pressure_under_the_sensor_noise():
    from bip_ros.sim.protocol import OpenLoopPolicy, Simulator, run_interactions, \
        bip_test_partners
    sim = Simulator.load(0)
    rest = np.asarray(sim.muscles.rest_pa, float)
    partner, info = bip_test_partners(seed=0, n_trained=1, n_new=0, speeds=('normal',),
                                      n_repetitions=1)[0]
    pol = OpenLoopPolicy(rest, np.clip(rest + 50e3, sim.muscles.min_pa, sim.muscles.max_pa),
                         0.2, 1.0)
    truth: list = []
    rec = run_interactions([partner], [pol], 2.0, sim=sim, infos=[info], truth=truth)[0]
    assert len(truth) == 1 and truth[0].shape == rec.state.shape
    err = rec.state - truth[0]
    assert np.std(err) == pytest.approx(sim.plant.sensor_noise_std_pa, rel=0.1)
    assert np.abs(truth[0][-1] - rest).max() > 20e3          # it is the moving pressure


def test_faster_replanning_reduces_the_rmse_and_mirrors_bip_node():
    from bip_ros import paths
    from bip_ros.core.model import BipModel
    from bip_ros.experiment.lag import measure, summarize_runs
    from bip_ros.params import node_spec
    from bip_ros.sim.closed_loop import BipPolicyConfig
    from bip_ros.sim.protocol import Simulator
    assert BipPolicyConfig().replan_hz == node_spec('bip_node')['publish_rate_hz'].default
    model = BipModel.load(paths.default_model_path())
    sim = Simulator.load(0)
    kw = dict(n_new=1, speeds=('normal',))
    paper = summarize_runs(measure(model, sim, False, config=BipPolicyConfig(replan_hz=3.0),
                                   **kw))['normal']
    now = summarize_runs(measure(model, sim, True, **kw))['normal']
    assert now['rmse_true_pa'] < 0.6 * paper['rmse_true_pa']
    assert now['rmse_pa'] < paper['rmse_pa']
    assert now['ttc'] <= paper['ttc'] + 0.005
    assert now['outside'] == 0
