"""core.interaction without rclpy: every start/end rule, on both sides of its threshold."""
from __future__ import annotations

import dataclasses
import math

import pytest

from bip_ros.core.interaction import EventKind, Interaction, InteractionConfig, Reason

CFG = InteractionConfig(start_threshold_m=0.05, pre_start_s=1.0, max_jump_m=0.15,
                        tracking_timeout_s=0.5, end_phase=0.97, end_still_s=1.0,
                        still_radius_m=0.02, max_duration_s=0.0, stall_timeout_s=0.0,
                        stall_min_progress=0.01)
REST = (0.3, -0.2, -0.1)
DT = 1.0 / 30.0


def cfg(**kw) -> InteractionConfig:
    return dataclasses.replace(CFG, **kw)


def at(dx=0.0, dy=0.0, dz=0.0, base=REST):
    return (base[0] + dx, base[1] + dy, base[2] + dz)


def idle_for(it: Interaction, seconds: float, t0: float = 0.0, xyz=REST) -> float:
    """Still hand observations for ``seconds``; returns the next time."""
    t = t0
    while t < t0 + seconds - 1e-9:
        assert it.observe(t, xyz) is None
        t += DT
    return t


def started(it: Interaction, t: float = 0.0) -> Interaction:
    ev = it.request_start(t)
    assert ev is not None and ev.started
    return it


# ---------------------------------------------------------------------- start
@pytest.mark.parametrize('d,starts', [(0.049, False), (0.051, True)])
def test_start_when_the_hand_leaves_the_threshold(d, starts):
    it = Interaction(CFG)
    t = idle_for(it, 0.5)
    assert it.initial == REST
    ev = it.observe(t, at(dx=d))
    assert it.active is starts
    if starts:
        assert ev.kind is EventKind.STARTED and ev.reason is Reason.MOVED and ev.t == t
        assert it.started_at == t and it.count == 1
        assert ev.samples[-1] == (t, at(dx=d))     # the current sample is fed too
    else:
        assert ev is None and it.started_at is None


def test_start_hands_over_pre_start_s_of_observations_oldest_first():
    it = Interaction(cfg(pre_start_s=0.5))
    t = idle_for(it, 2.0)
    ev = it.observe(t, at(dx=0.1))
    stamps = [s for s, _ in ev.samples]
    assert stamps == sorted(stamps)
    assert t - stamps[0] <= 0.5 + 1e-9 and t - stamps[0] > 0.5 - DT - 1e-9
    assert len(ev.samples) in (15, 16)               # 0.5 s at 30 Hz (+ the boundary one)


def test_pre_start_zero_keeps_only_the_latest_observation():
    it = Interaction(cfg(pre_start_s=0.0))
    t = idle_for(it, 1.0)
    ev = it.request_start(t)
    assert ev.reason is Reason.REQUESTED and len(ev.samples) == 1
    assert ev.samples[0][0] == pytest.approx(t - DT)


def test_request_start_without_observations_and_while_active():
    it = Interaction(CFG)
    ev = it.request_start(3.0)
    assert ev.started and ev.samples == () and it.started_at == 3.0
    assert it.request_start(3.1) is None             # one is running already
    assert it.count == 1


@pytest.mark.parametrize('jump,recaptured', [(0.14, False), (0.16, True)])
def test_a_jump_while_idle_recaptures_the_initial_position(jump, recaptured):
    it = Interaction(cfg(start_threshold_m=0.2))
    t = idle_for(it, 0.5)
    new = at(dy=jump)
    ev = it.observe(t, new)
    assert ev is None
    assert it.initial == (new if recaptured else REST)
    # a recaptured track measures the next movement from the new position
    ev = it.observe(t + DT, at(dy=jump + 0.1))
    assert (ev is None) is recaptured


def test_after_a_jump_the_pre_start_buffer_starts_again():
    it = Interaction(cfg(start_threshold_m=0.05))
    t = idle_for(it, 1.0)
    new = at(dz=0.3)
    t = idle_for(it, 0.2, t, new)
    ev = it.observe(t, at(dz=0.4))
    assert ev.started and all(math.dist(y, new) < 0.2 for _, y in ev.samples)


# ---------------------------------------------------------------------- end: tracking
def test_tracking_lost_ends_and_observations_are_ignored_until_it_returns():
    it = started(Interaction(CFG))
    ev = it.set_tracking(False, 1.0)
    assert ev.ended and ev.reason is Reason.TRACKING_LOST and not it.active
    assert it.observe(1.1, at(dx=0.5)) is None and it.initial is None
    assert it.request_start(1.2) is None             # nothing to follow
    assert it.set_tracking(False, 1.3) is None
    assert it.set_tracking(True, 1.4) is None
    assert it.observe(1.5, at(dx=0.5)) is None       # a new initial position, no start
    assert it.initial == at(dx=0.5)


@pytest.mark.parametrize('gap,ends', [(0.49, False), (0.51, True)])
def test_no_valid_hand_for_tracking_timeout_ends_on_the_receivers_clock(gap, ends):
    it = started(Interaction(CFG))
    it.observe(1.0, REST, phase=0.1, now=1.2)        # stamps lag the receiver by 0.2 s
    ev = it.tick(1.2 + gap)
    assert (ev is not None) is ends and it.active is not ends
    if ends:
        assert ev.reason is Reason.TRACKING_TIMEOUT


def test_tick_ends_a_requested_interaction_that_never_sees_a_hand():
    it = started(Interaction(CFG), 0.0)
    assert it.tick(0.01).reason is Reason.TRACKING_TIMEOUT
    assert it.tick(0.02) is None                      # idle: nothing to check


# ---------------------------------------------------------------------- end: completed
def _run_still(it, t, phase, seconds, xyz=REST):
    ev = None
    while ev is None and seconds > 1e-9:
        ev = it.observe(t, xyz, phase=phase)
        t += DT
        seconds -= DT
    return ev, t


@pytest.mark.parametrize('phase,ends', [(0.969, False), (0.97, True)])
def test_completed_needs_the_end_phase(phase, ends):
    it = started(Interaction(CFG))
    ev, _ = _run_still(it, 0.0, phase, 1.5)
    assert (ev is not None) is ends
    if ends:
        assert ev.reason is Reason.COMPLETED and ev.t == pytest.approx(1.0, abs=DT + 1e-9)


@pytest.mark.parametrize('still_s,ends', [(0.95, False), (1.05, True)])
def test_completed_needs_end_still_s_of_stillness(still_s, ends):
    it = started(Interaction(CFG))
    ev, _ = _run_still(it, 0.0, 0.99, still_s)
    assert (ev is not None) is ends


@pytest.mark.parametrize('radius,ends', [(0.019, True), (0.021, False)])
def test_still_means_within_still_radius_of_the_anchor(radius, ends):
    it = started(Interaction(CFG))
    t, ev = 0.0, None
    for k in range(60):                   # 2 s alternating between the anchor and +radius
        ev = ev or it.observe(t, at(dx=radius * (k % 2)), phase=0.99)
        t += DT
    assert (ev is not None and ev.reason is Reason.COMPLETED) is ends


def test_after_completion_the_next_interaction_needs_a_new_movement():
    it = started(Interaction(CFG))
    ev, t = _run_still(it, 0.0, 0.99, 2.0, xyz=at(dx=0.3))
    assert ev.reason is Reason.COMPLETED
    assert it.observe(t, at(dx=0.3)) is None          # new initial position: the end point
    assert it.initial == at(dx=0.3)
    assert it.observe(t + DT, at(dx=0.2)).reason is Reason.MOVED
    assert it.count == 2


# ---------------------------------------------------------------------- end: timeouts
@pytest.mark.parametrize('t_obs,ends', [(9.9, False), (10.0, True)])
def test_max_duration(t_obs, ends):
    it = started(Interaction(cfg(max_duration_s=10.0)), 0.0)
    it.observe(5.0, at(dx=0.1), phase=0.5)
    ev = it.observe(t_obs, at(dx=0.3), phase=0.6)
    assert (ev is not None) is ends
    if ends:
        assert ev.reason is Reason.MAX_DURATION


def test_max_duration_zero_is_no_limit():
    it = started(Interaction(CFG), 0.0)
    for k in range(100):
        assert it.observe(10.0 * k, at(dx=0.05 * (k % 2)), phase=0.01 * k % 0.9) is None


@pytest.mark.parametrize('progress,ends', [(0.009, True), (0.011, False)])
def test_stall_ends_an_interaction_that_makes_no_phase_progress(progress, ends):
    """Moving hand (never still), phase creeping ``progress`` per 2.9 s: a 3 s stall timeout
    ends it only when the progress is below stall_min_progress."""
    it = started(Interaction(cfg(stall_timeout_s=3.0)), 0.0)
    ev, phase = None, 0.2
    for k in range(40):
        t = k * 0.1
        phase = 0.2 + progress * (k // 29)
        ev = ev or it.observe(t, at(dx=0.03 * (k % 2)), phase=phase)
    assert (ev is not None) is ends
    if ends:
        assert ev.reason is Reason.STALLED and ev.t == pytest.approx(3.0)


def test_stall_timeout_zero_is_off():
    it = started(Interaction(CFG), 0.0)
    for k in range(300):
        assert it.observe(k * 0.1, at(dx=0.03 * (k % 2)), phase=0.0) is None


def test_phase_is_required_while_active():
    it = started(Interaction(CFG))
    with pytest.raises(ValueError, match='phase'):
        it.observe(0.1, REST)


# ---------------------------------------------------------------------- reset, config
def test_reset_ends_with_its_reason_and_forgets_the_track():
    it = Interaction(CFG)
    idle_for(it, 0.3)
    assert it.reset(0.4) is None and it.initial is None    # idle: nothing ended
    started(it, 0.5)
    ev = it.reset(0.6, Reason.DEACTIVATED)
    assert ev.ended and ev.reason is Reason.DEACTIVATED and it.last_event is ev
    assert not it.active and it.initial is None


def test_update_config_applies_from_the_next_observation():
    it = Interaction(CFG)
    t = idle_for(it, 0.3)
    it.update_config(cfg(start_threshold_m=0.5))
    assert it.observe(t, at(dx=0.1)) is None


def test_bad_inputs_and_configs_are_refused():
    it = Interaction(CFG)
    for bad in [(math.nan, 0.0, 0.0), (0.0, 0.0), (0.0, math.inf, 0.0)]:
        with pytest.raises(ValueError):
            it.observe(0.0, bad)
    with pytest.raises(ValueError, match='tracking_timeout_s'):
        cfg(tracking_timeout_s=0.0)
    with pytest.raises(ValueError, match='end_still_s'):
        cfg(end_still_s=-1.0)
    with pytest.raises(ValueError, match='pre_start_s'):
        cfg(pre_start_s=math.nan)
    params = {f.name: getattr(CFG, f.name) for f in dataclasses.fields(CFG)}
    assert InteractionConfig.from_mapping({**params, 'other': 1}) == CFG


# ---------------------------------------------------------------------- the simulator's use
@pytest.fixture(scope='module')
def sim_model():
    import numpy as np

    from bip_ros.core.model import BipModel
    from bip_ros.experiment.interactions import recording_array
    from bip_ros.sim.protocol import Simulator, training_set
    sim = Simulator.load(0)
    demos = training_set(seed=0, n_participants=1, n_repetitions=1, sim=sim)
    names = ['hand_x', 'hand_y', 'hand_z', *sim.muscles.names]
    return sim, BipModel.train([recording_array(d) for d in demos], slice(0, 3),
                               dof_names=names), np


@pytest.mark.parametrize('speed', ['normal', 'none'])
def test_closed_loop_started_by_movement_runs_the_same_rules(sim_model, speed):
    """BipPolicy with ``start_at=None`` and bip_node-like thresholds: nothing is assimilated
    and the reference is rest until the hand moves; then the pre-start samples come first."""
    from bip_ros.sim.closed_loop import BipPolicy, BipPolicyConfig
    from bip_ros.sim.protocol import bip_test_partners, run_interaction
    sim, model, np = sim_model
    rules = cfg(end_still_s=3.0, max_duration_s=60.0, stall_timeout_s=10.0)
    pol = BipPolicy(model, sim.muscles, BipPolicyConfig(interaction=rules, start_at=None))
    partner, info = bip_test_partners(seed=0, n_trained=1, n_new=0, speeds=(speed,),
                                      n_repetitions=1)[0]
    rec = run_interaction(partner, pol, 10.0, sim=sim, infos=[info])
    rest = np.asarray(sim.muscles.rest_pa)
    events = pol.history.events
    if speed == 'none':
        assert events == [] and pol.history.t == [] and pol.history.steps == []
        assert np.allclose(rec.reference, rest)
        return
    start = events[0]
    assert start.started and start.reason is Reason.MOVED and start.t > 0.5
    h = pol.history
    assert h.t[0] == pytest.approx(start.samples[0][0])
    assert start.t - h.t[0] <= rules.pre_start_s + 1e-9
    before = rec.reference_t < start.t - 1e-9
    assert before.any() and np.allclose(rec.reference[before], rest)
    assert h.phase[-1] > 0.8 and len(h.steps) > 5
