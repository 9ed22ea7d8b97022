"""trajectory_player in-process: plays a library trajectory as /pam/reference, never faster
than the rate limit, glides to rest at the end and on cancel; play is refused for an unknown
id, while busy and when not active; a bad library fails configure with one line."""
from __future__ import annotations


import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from node_harness import call
from bip_ros.io.trajectory_library import (TrajectoryLibrary, library_document, ramp_trajectory,
                                           save_library)
from bip_ros.params import MuscleSet
from bip_ros.ros.convert import stamp_to_sec
from bip_ros.ros.nodes.trajectory_player import TrajectoryPlayer
from bip_ros.ros.qos import LATCHED_QOS, RELIABLE_QOS
from bip_ros.ros.runtime import TransitionFailed

MUSCLES = MuscleSet.load()
REST = np.asarray(MUSCLES.rest_pa, float)
J = MUSCLES.names.index('biceps_long')


@pytest.fixture(scope='module', autouse=True)
def ros(ros_context):
    yield


def _library(tmp_path):
    """A: rest -> +100 kPa on biceps_long over 0.3 s, held to 0.6 s. FAR: starts 300 kPa
    above rest (the limiter must slew there). LONG: +200 kPa, held 20 s (for cancel)."""
    up = REST.copy()
    up[J] += 100000.0
    far = REST.copy()
    far[J] += 300000.0
    long_end = REST.copy()
    long_end[J] += 200000.0
    trajs = (ramp_trajectory('A', REST, up, 0.1, 0.3, 0.6),
             ramp_trajectory('FAR', far, far, 0.0, 0.5, 1.5),
             ramp_trajectory('LONG', REST, long_end, 0.0, 0.4, 20.0))
    path = tmp_path / 'lib.yaml'
    save_library(TrajectoryLibrary(MUSCLES.names, trajs), path)
    return path


class PlayerRig:
    def __init__(self, make_rig, library, **params):
        overrides = [Parameter('library', value=str(library))]
        overrides += [Parameter(k, value=v) for k, v in params.items()]
        self.player = TrajectoryPlayer(parameter_overrides=overrides)
        self.rig = make_rig(self.player, name='player_test')
        n = self.rig.node
        self.refs: list[tuple[float, np.ndarray]] = []
        self.status: list[DiagnosticStatus] = []
        n.create_subscription(JointState, '/pam/reference', self._ref, RELIABLE_QOS)
        n.create_subscription(DiagnosticStatus, '/trajectory_player/status',
                              self.status.append, LATCHED_QOS)
        self.play_cli = n.create_client(Trigger, '/trajectory_player/play')
        self.cancel_cli = n.create_client(Trigger, '/trajectory_player/cancel')
        self.param_cli = n.create_client(SetParameters, '/trajectory_player/set_parameters')

    def _ref(self, msg):
        assert list(msg.name) == list(MUSCLES.names)
        self.refs.append((stamp_to_sec(msg.header.stamp), np.asarray(msg.position)))

    def set_id(self, tid):
        req = SetParameters.Request(parameters=[Parameter('trajectory_id', value=tid)
                                                .to_parameter_msg()])
        assert call(self.rig.ex, self.param_cli, req).results[0].successful

    def play(self, tid):
        self.set_id(tid)
        return call(self.rig.ex, self.play_cli, Trigger.Request())

    def state(self):
        return self.status[-1].message if self.status else None

    def value(self, key):
        return {kv.key: kv.value for kv in self.status[-1].values}[key]

    def wait_state(self, *states, timeout=10.0):
        return self.rig.spin(timeout, until=lambda: self.state() in states)


def _rate_ok(refs, rate, player):
    """Every step within the rate limit over the largest dt the player's limiter allows."""
    p = np.array([r for _, r in refs])
    cap_s = player.playback.limiter.max_dt_s
    return np.all(np.abs(np.diff(p, axis=0)) <= rate * cap_s + 1e-6)


def test_plays_a_trajectory_then_glides_to_rest_and_reports_done(make_rig, tmp_path):
    r = PlayerRig(make_rig, _library(tmp_path), glide_to_rest_s=0.3)
    assert r.wait_state('idle', timeout=3.0)
    assert r.rig.spin(2.0, until=lambda: len(r.refs) > 5)
    assert np.allclose(r.refs[-1][1], REST)              # idle: rest
    resp = r.play('A')
    assert resp.success, resp.message
    assert r.wait_state('playing', timeout=2.0)
    assert r.wait_state('done', timeout=10.0)
    seen = [s.message for s in r.status]
    assert seen.index('playing') < seen.index('gliding') < seen.index('done')
    assert float(r.value('progress')) == pytest.approx(1.0)
    assert r.value('trajectory_id') == 'A' and float(r.value('elapsed_s')) >= 0.6
    peak = max(ref[J] for _, ref in r.refs)
    assert peak == pytest.approx(REST[J] + 100000.0, abs=1.0)     # reached the end posture
    r.rig.spin(0.2)
    assert np.allclose(r.refs[-1][1], REST, atol=1.0)             # and back at rest
    assert _rate_ok(r.refs, MUSCLES.max_rate_pa_s, r.player)
    assert r.play('A').success                                    # done: may play again


def test_rate_limit_holds_when_the_trajectory_starts_far_from_rest(make_rig, tmp_path):
    frac = 0.25
    r = PlayerRig(make_rig, _library(tmp_path), max_rate_fraction=frac)
    assert r.rig.spin(2.0, until=lambda: len(r.refs) > 3)
    assert r.play('FAR').success
    target = REST[J] + 300000.0
    assert r.rig.spin(5.0, until=lambda: r.refs[-1][1][J] >= target - 1.0)
    moving = [t for t, p in r.refs if p[J] > REST[J] + 1.0]
    at = next(t for t, p in r.refs if p[J] >= target - 1.0)
    slew_s = 300000.0 / (MUSCLES.max_rate_pa_s[J] * frac)        # 1.2 s at the limit
    print(f'\nFAR: 300 kPa in {at - moving[0]:.3f} s (rate limit: >= {slew_s:.3f} s)')
    # the first moving reference already carries one step, of at most the limiter's dt cap
    # (a late tick's measured dt, up to max_dt_s, not the nominal 1 / rate_hz)
    step_s = r.player.playback.limiter.max_dt_s
    assert at - moving[0] >= slew_s - step_s - 1e-6             # never faster (one step)
    assert _rate_ok(r.refs, MUSCLES.max_rate_pa_s * frac, r.player)
    assert r.wait_state('done', timeout=10.0)
    assert r.player.playback.limiter.rate_hits > 0               # the limiter did act


def test_cancel_glides_to_rest_from_where_it_is(make_rig, tmp_path):
    r = PlayerRig(make_rig, _library(tmp_path), glide_to_rest_s=0.5)
    assert r.play('LONG').success
    assert r.rig.spin(5.0, until=lambda: r.refs and r.refs[-1][1][J] > REST[J] + 150000.0)
    resp = call(r.rig.ex, r.cancel_cli, Trigger.Request())
    assert resp.success, resp.message
    t_cancel, p_cancel = r.refs[-1][0], r.refs[-1][1][J]
    assert r.wait_state('cancelled', timeout=5.0)
    assert 'gliding' in [s.message for s in r.status]
    r.rig.spin(0.2)
    after = [(t, p[J]) for t, p in r.refs if t >= t_cancel]
    assert np.allclose(r.refs[-1][1], REST, atol=1.0)
    assert all(b <= a + 1e-6 for (_, a), (_, b) in zip(after, after[1:]))   # monotone down
    at_rest = next(t for t, p in after if p <= REST[J] + 1.0)
    assert p_cancel < REST[J] + 200000.0 + 1.0
    assert at_rest - t_cancel >= 0.5 - 0.05                       # glide_to_rest_s
    assert float(r.value('progress')) < 0.1                       # 20 s trajectory, cut short
    assert not call(r.rig.ex, r.cancel_cli, Trigger.Request()).success   # nothing to cancel


def test_unknown_id_and_busy_are_refused_with_a_reason(make_rig, tmp_path):
    r = PlayerRig(make_rig, _library(tmp_path))
    resp = r.play('NOPE')
    assert not resp.success and 'unknown trajectory id' in resp.message and 'LONG' in resp.message
    assert r.play('LONG').success
    resp = r.play('A')
    assert not resp.success and 'busy' in resp.message


def test_not_active_is_refused(make_rig, tmp_path):
    r = PlayerRig(make_rig, _library(tmp_path), autostart=False)
    resp = r.play('A')
    assert not resp.success and 'not active' in resp.message
    assert r.player.trigger_configure() is not None and r.player.lifecycle_state == 'inactive'
    resp = r.play('A')
    assert not resp.success and 'not active' in resp.message
    r.rig.spin(0.3)
    assert not r.refs                                             # nothing published


def test_bad_library_fails_configure_with_one_line(make_rig, tmp_path):
    import yaml
    doc = library_document(TrajectoryLibrary(MUSCLES.names, (
        ramp_trajectory('A', REST, REST, 0.0, 1.0, 2.0),)))
    doc['trajectories'][0]['pressures_pa']['biceps_long'][2] = 9e6
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump(doc))
    player = TrajectoryPlayer(parameter_overrides=[Parameter('library', value=str(bad))])
    with pytest.raises(TransitionFailed) as info:
        make_rig(player, name='player_bad')
    line = str(info.value)
    assert '\n' not in line
    assert "trajectory 'A'" in line and "muscle 'biceps_long'" in line and 'sample 2' in line
    assert player.status_values()[0] == 'fault'


def test_sim_partner_in_follow_mode_reacts_to_the_played_trajectory(make_rig):
    """The collection graph's partner (graph/collection.py: follow, wait_for_restart,
    start_delay_s 0) stays at rest until restarted, then follows the hand the player moves."""
    from geometry_msgs.msg import PointStamped

    from bip_ros.ros.nodes.pam_driver import PamDriver
    from bip_ros.ros.nodes.sim_partner import SimPartner
    from bip_ros.sim.loopback_io import LoopbackValveIO
    from bip_ros.sim.plant import PlantParams
    io = LoopbackValveIO(MUSCLES.names, PlantParams.load(), p0=REST, safe_pa=REST)
    driver = PamDriver(io, parameter_overrides=[
        Parameter('backend', value='internal'), Parameter('autostart', value=True)])
    partner = SimPartner(parameter_overrides=[
        Parameter('mode', value='follow'), Parameter('wait_for_restart', value=True),
        Parameter('start_delay_s', value=0.0)])
    r = PlayerRig(make_rig, '')                 # the shipped library
    r.rig.add(driver)
    r.rig.add(partner)
    hands = []
    r.rig.node.create_subscription(PointStamped, '/human/right_hand',
                                   lambda m: hands.append((m.point.x, m.point.y, m.point.z)),
                                   RELIABLE_QOS)
    restart = r.rig.node.create_client(Trigger, '/sim_partner/restart')
    assert r.rig.spin(5.0, until=lambda: len(hands) > 10)
    rest_hand = np.array(hands[-1])
    assert call(r.rig.ex, restart, Trigger.Request()).success
    assert r.play('T07').success

    def gap() -> float:
        return float(np.linalg.norm(np.array(hands[-1]) - partner.robot_hand))

    # the trajectory ramps until 4 s and holds to 10 s: the person reaches the robot hand
    assert r.rig.spin(9.0, until=lambda: float(r.value('progress')) >= 0.45 and gap() < 0.1), \
        f'{gap():.3f} m from the robot hand at progress {r.value("progress")}'
    moved = np.linalg.norm(np.array(hands[-1]) - rest_hand)
    print(f'\nfollow partner: moved {moved:.3f} m, {gap():.3f} m from the robot hand at '
          f'progress {r.value("progress")}')
    assert moved > 0.2 and r.state() == 'playing'
    assert call(r.rig.ex, r.cancel_cli, Trigger.Request()).success
