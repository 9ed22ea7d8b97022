"""`bip-ros report --quick` end to end, and the closed-loop BipPolicy on its own."""
import json

import numpy as np
import pytest

from bip_ros.cli import main
from bip_ros.core.model import BipModel
from bip_ros.experiment.claims import CLAIMS
from bip_ros.experiment.interactions import recording_array
from bip_ros.sim.closed_loop import BipPolicy, BipPolicyConfig
from bip_ros.sim.partner import Partner, PartnerConfig
from bip_ros.sim.protocol import Simulator, bip_test_partners, run_interaction, training_set

FIGURES = ('ttc.png', 'phase_periods.png', 'phase_distributions.png',
           'predicted_trajectory.png', 'correlations.png', 'correlation_histogram.png',
           'hand_distributions.png')


@pytest.fixture(scope='module')
def quick_report(tmp_path_factory):
    out = tmp_path_factory.mktemp('report')
    rc = main(['report', '--quick', '--quiet', '--out', str(out)])
    return rc, out


def test_quick_report_writes_markdown_json_and_figures(quick_report):
    rc, out = quick_report
    assert rc == 0
    md = (out / 'report.md').read_text()
    assert '## 1. Time-to-Completion' in md and 'took' in md
    for name in FIGURES:
        assert (out / name).stat().st_size > 10_000, name
        assert f'({name})' in md, name


def test_ttc_table_values_lie_in_zero_one(quick_report):
    _, out = quick_report
    summary = json.loads((out / 'report.json').read_text())
    cells = summary['ttc']
    rows = {k.split('|')[0] for k in cells}
    assert rows == {'BIP (fast)', 'BIP (normal)', 'BIP (slow)', *(f'Static ({k})' for k in
                                                                  range(1, 5))}
    for key, cell in cells.items():
        assert cell['n'] >= 1, key
        assert all(0 < v <= 1 for v in cell['values']), key
        assert 0 < cell['mean'] <= 1
    assert sum(c['best'] for k, c in cells.items() if k.endswith('|All')) == 1
    md = (out / 'report.md').read_text()
    assert md.count('| BIP (') >= 3 and md.count('| Static (') >= 4


def test_phase_distributions_are_not_empty(quick_report):
    _, out = quick_report
    phase = json.loads((out / 'report.json').read_text())['phase']
    assert set(phase) == {'fast', 'normal', 'slow', 'none', 'pause'}
    for group, per in phase.items():
        assert set(per) == {'before', 'moving', 'after'}
        for period, d in per.items():
            ph, vel = np.asarray(d['phase']), np.asarray(d['phase_velocity'])
            assert ph.size > 0 and ph.size == vel.size, (group, period)
            assert np.all((ph >= 0) & (ph <= 1)) and np.all(vel >= 0)
    # the phase advances while the hand moves
    assert np.median(phase['normal']['after']['phase']) > np.median(
        phase['normal']['before']['phase'])


def test_claims_table_has_one_row_per_claim(quick_report):
    _, out = quick_report
    claims = json.loads((out / 'report.json').read_text())['claims']
    assert [c['key'] for c in claims] == [c[0] for c in CLAIMS]
    assert all(c['verdict'] in ('holds', 'does not hold', 'not testable') for c in claims)
    assert all(c['evidence'] for c in claims)
    md = (out / 'report.md').read_text()
    section = md.split("## 6. The paper's claims")[1].split('### 6a.')[0]
    rows = [line for line in section.splitlines() if line.startswith('| ') and
            line.split('|')[1].strip().isdigit()]
    assert len(rows) == len(CLAIMS)


def test_report_marks_what_the_simulation_builds_in_and_runs_the_fair_comparison(quick_report):
    _, out = quick_report
    summary = json.loads((out / 'report.json').read_text())
    marks = {c['key']: c['by_construction'] for c in summary['claims']}
    assert {k for k, v in marks.items() if v} == {'ttc_new', 'ttc_all', 'ttc_variance',
                                                  'moves_earlier', 'correlations', 'histogram'}
    fair = summary['fair_comparison']
    assert fair['n_static_interactions'] == 8 and 'leading partners' in fair['design']
    assert [c['key'] for c in fair['claims']] == ['ttc_new', 'ttc_all', 'ttc_variance',
                                                  'moves_earlier']
    by_key = {c['key']: c for c in summary['claims']}
    for c in fair['claims']:
        assert c['verdict_paper_protocol'] == by_key[c['key']]['verdict'] and c['by_construction']
    # the leading static partners are BIP's own: the hands, so the hand-speed peaks, coincide
    earlier = fair['claims'][3]
    assert earlier['numbers']['peak_bip_s'] == earlier['numbers']['peak_static_s']
    assert earlier['verdict'] == 'does not hold'
    md = (out / 'report.md').read_text()
    assert '### 6a. Without the built-in lead (fair comparison)' in md
    assert md.count('| yes: ') >= 2 and 'built in by the simulation |' in md


def test_graph_limit_without_graph_is_a_clear_error(tmp_path, capsys):
    # --graph itself runs the graph (test_report_graph.py); its hidden size option needs it
    for extra in (['--graph-limit', '2'], ['--graph', '--graph-limit', '0']):
        assert main(['report', *extra, '--out', str(tmp_path)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and '--graph-limit' in err[0]


# ---------------------------------------------------------------------- BipPolicy
@pytest.fixture(scope='module')
def sim():
    return Simulator.load(0)


@pytest.fixture(scope='module')
def model(sim):
    demos = training_set(seed=0, n_participants=1, n_repetitions=1, sim=sim)
    names = ['hand_x', 'hand_y', 'hand_z', *sim.muscles.names]
    return BipModel.train([recording_array(d) for d in demos], slice(0, 3), dof_names=names)


def _partner(speed):
    return bip_test_partners(seed=0, n_trained=1, n_new=0, speeds=(speed,), n_repetitions=1)[0]


def test_policy_stays_near_rest_when_the_partner_never_moves(sim, model):
    partner, info = _partner('none')
    pol = BipPolicy(model, sim.muscles)
    rec = run_interaction(partner, pol, 10.0, sim=sim, infos=[info])
    rest = np.asarray(sim.muscles.rest_pa)
    assert np.abs(rec.reference - rest).max() < 10e3          # < 0.01 MPa
    assert pol.history.phase[-1] < 0.3
    assert pol.history.phase_velocity[-1] < 0.1 * model.phase_velocity_mean


def test_policy_phase_ends_near_one_with_a_normal_partner(sim, model):
    partner, info = _partner('normal')
    pol = BipPolicy(model, sim.muscles)
    rec = run_interaction(partner, pol, 10.0, sim=sim, infos=[info])
    h = pol.history
    # every sample stamped up to the last 10 Hz policy call (9.9 s) was assimilated
    assert len(h.t) == int(np.sum(rec.hand_t <= rec.reference_t[-1] + 1e-9)) == 298
    assert len(h.steps) == 100               # 10 Hz re-plans (bip_node's default) over 10 s
    assert np.all(np.diff(h.phase) >= -0.05)
    assert h.phase[-1] > 0.85
    lo, hi = sim.muscles.min_pa, sim.muscles.max_pa
    assert np.all(rec.reference >= lo) and np.all(rec.reference <= hi)
    assert np.abs(rec.reference[-1] - sim.muscles.rest_pa).max() > 20e3   # it did engage
    # it followed: at the end the robot hand is where the partner's hand aims (robot hand +
    # contact offset), far nearer than a robot at rest or one that ran the prior mean
    # (measured: 0.03 and 0.09 of their distances)
    offset = np.asarray(PartnerConfig.load().contact_offset_xyz)
    human = np.nanmean(rec.hand[-15:], axis=0)
    miss = {k: float(np.linalg.norm(sim.robot.hand_position(p) + offset - human)) for k, p in
            (('bip', rec.state[-1]), ('rest', np.asarray(sim.muscles.rest_pa)),
             ('prior', model.mean_trajectory(300)[-1, 3:]))}
    assert miss['bip'] < 0.25 * miss['rest'] and miss['bip'] < 0.5 * miss['prior'], miss
    step = h.steps[5]
    assert step.controlled.shape == (step.times.shape[0], sim.muscles.n)
    assert np.all(np.diff(step.times) > 0)


def test_policy_replans_every_observation_when_asked(sim, model):
    partner, info = _partner('fast')
    pol = BipPolicy(model, sim.muscles, BipPolicyConfig(replan_hz=30.0,
                                                         record_trajectories=False))
    run_interaction(partner, pol, 2.0, sim=sim, infos=[info])
    assert len(pol.history.steps) == len(pol.history.t) == 58   # samples up to t = 1.9 s
    assert pol.history.steps[0].times is None


def test_policy_rejects_a_model_of_the_wrong_shape(sim):
    x = np.random.default_rng(0).standard_normal((50, 5))
    small = BipModel.train([x, x + 0.1, x - 0.1], slice(0, 3))
    with pytest.raises(ValueError, match='muscles'):
        BipPolicy(small, sim.muscles)


def test_dropouts_only_advance_the_filter(sim, model):
    from bip_ros.core.filter_config import FilterConfig     # no still-hand hold: every sample counts
    pol = BipPolicy(model, sim.muscles, BipPolicyConfig(filter=FilterConfig(
        stillness_false_alarm=0.0)))
    hand = np.tile(Partner(_partner('none')[0].params, 'none', 'lead').params.rest_hand, (4, 1))
    hand[2] = np.nan
    t = np.arange(4) / 30.0
    ref = pol(0.1, t, hand)
    assert np.all(np.isfinite(ref)) and len(pol.history.t) == 4
    assert pol.filter.n_updates == 3


@pytest.mark.parametrize('hz', [3.0, 10.0, 30.0])
def test_figure_step_is_the_papers_17th_step_time_at_any_replan_rate(hz):
    from types import SimpleNamespace
    from bip_ros.experiment.figures import inference_step
    steps = [SimpleNamespace(t=0.2 + k / hz, phase=0.04 * k / hz) for k in range(int(9 * hz))]
    k = inference_step(steps)
    assert steps[k].t == pytest.approx(0.2 + 16 / 3, abs=0.5 / hz + 1e-9)
    fast = [SimpleNamespace(t=st.t, phase=0.3 * st.t) for st in steps]   # phase 0.5 at 1.67 s
    assert fast[inference_step(fast)].phase >= 0.5 > fast[inference_step(fast) - 1].phase
