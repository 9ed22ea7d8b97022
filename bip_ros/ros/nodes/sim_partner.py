"""``sim_partner``: the simulated human (``bip_ros.sim.partner.Partner``) in the graph.

Publishes ``/human/right_hand`` at ``rate_hz`` (30 Hz) stamped with the node clock and
``/human/tracking`` (latched). The reach starts ``start_delay_s`` after the node starts (lead
mode, the default: the participant's own seeded end point) or, in follow mode, when the robot
hand moves; the robot hand is computed from ``/pam/state`` with ``RobotModel.hand_position``.
``/sim_partner/restart`` (Trigger) starts a new reach from rest (next repetition's seed);
with ``wait_for_restart`` the hand stays at rest until the first call (launcher, tests); with
``wait_for_bip`` until bip_node is active (its first ``bip/active`` message; the launch
file), then ``start_delay_s``. ``repeat_after_s`` >= 0 offers the hand again (the next
repetition, from rest) that long after each interaction ends (``bip/active`` true -> false).
Run-time changes of the participant, speed, seed, pause, start delay, goal and robot seed
apply at the next repetition; ``tracking_loss_at_s``, ``frame_id`` and ``rate_hz`` at once.
Samples lost to ``dropout_probability`` are not published (a tracker that loses the hand
sends nothing); ``tracking_loss_at_s`` > 0 simulates the person leaving at that time after the
start (``/human/tracking`` False, no more samples).
``/pam/state`` messages with wrong names or lengths, NaN/inf or pressures more than
``state_margin_pa`` outside the muscle limits, or above ``state_max_rate_hz``, are dropped
and counted in ``/diagnostics``.

``scenario`` (string, settable at run time through ``/sim_partner/set_parameters``) replaces
the partner by an exact one: JSON ``{"partner": bip_ros.sim.partner.partner_to_dict(...),
"start_time": s}``. It applies when set: the hand holds the new participant's rest position
(the partner's t = 0) until ``start_time`` (node clock, s; absent: ``start_delay_s`` from
now), then reaches; ``/sim_partner/restart`` replays it from ``start_delay_s``. ``bip-ros
report --graph`` drives the BIP scenarios of the protocol this way.
"""
from __future__ import annotations

import json

import numpy as np
from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from bip_ros.ros.convert import now_sec, sec_to_stamp
from bip_ros.ros.declare import declare_params, muscle_set
from bip_ros.ros.diagnostics import Diagnostics, RateMeter
from bip_ros.ros.inputs import DropLog, InputSet, bool_data, joint_values
from bip_ros.ros.qos import (LATCHED_QOS, SENSOR_QOS, STATE_REPEAT_S, STATE_SUB_QOS,
                             STREAM_QOS)
from bip_ros.ros.runtime import StartupError, run
from bip_ros.params.nodes.sim_partner import INTERACTIONS, SPEC
from bip_ros.sim.partner import (Partner, PartnerConfig, lead_goal, make_participants,
                                 partner_from_dict)
from bip_ros.sim.robot import RobotModel


def sequence_entry(sequence, repetition: int, default: str) -> str:
    """Entry ``repetition`` (cyclic) of ``sequence`` without its empty names, or
    ``default`` when none is left."""
    names = [str(n) for n in sequence if str(n)]
    return names[repetition % len(names)] if names else default


class SimPartner(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('sim_partner', **kwargs)
        # the writable parameters are read from self.p where used (see the module doc)
        self.p = p = declare_params(self, SPEC, self._apply_params, check=self._scenario_reason)
        self.muscles = muscle_set(p)
        self.mode, self.wait = p['mode'], p['wait_for_restart']
        self.wait_bip = bool(p['wait_for_bip'])
        self.state_margin, state_rate = p['state_margin_pa'], p['state_max_rate_hz']
        scenario = p['scenario']
        try:
            self.config = (PartnerConfig.load(p['config_path']) if p['config_path']
                           else PartnerConfig.from_params(p))
        except Exception as exc:  # noqa: BLE001 - ConfigError, OSError: one line
            raise StartupError(f'sim_partner config: {exc}') from None
        self._robot_seed = p['robot_seed']
        self.robot = RobotModel(self.muscles, seed=self._robot_seed)
        self.robot_hand = self.robot.rest_hand
        self.repetition = 0
        self._bip_active = None          # last bip/active value (None: none seen yet)
        self._repeat_at = None           # node time of the next offer (repeat_after_s)
        self._tracking_sent = 0.0        # node time human/tracking was last sent
        self.drops = DropLog(self)
        self.inputs = InputSet(self, self.drops)
        self._state_p = None
        self.pub_hand = self.create_publisher(PointStamped, 'human/right_hand', STREAM_QOS)
        self.pub_tracking = self.create_publisher(Bool, 'human/tracking', LATCHED_QOS)
        self.state_input = self.inputs.subscribe(
            JointState, 'pam/state', SENSOR_QOS, validate=self._check_state,
            deliver=self._take_state, max_rate_hz=state_rate, burst=50,
            flood_text='above state_max_rate_hz')
        self.bip_topic = self.resolve_topic_name('bip/active')
        self.bip_input = self.inputs.subscribe(Bool, 'bip/active', STATE_SUB_QOS,
                                               validate=bool_data, deliver=self._take_bip_active)
        self.create_service(Trigger, '~/restart', self._srv_restart)
        self.rate = RateMeter()
        self.diag = Diagnostics(self)
        self.diag.add('partner', self._diag)
        self.diag.add_inputs(self.inputs)
        self.scenario = None
        self._new_partner()
        if scenario:
            try:
                self._apply_scenario(*self.parse_scenario(scenario))
            except ValueError as exc:
                raise StartupError(f'parameter scenario: {exc}') from None
        self.timer = self.create_timer(1.0 / p['rate_hz'], self._tick)

    @staticmethod
    def parse_scenario(text: str) -> tuple[dict, float | None]:
        """(partner description, start_time or None); ``ValueError`` when malformed."""
        try:
            d = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f'not JSON ({exc})') from None
        if not isinstance(d, dict) or not isinstance(d.get('partner'), dict):
            raise ValueError('expected an object with a "partner" object')
        partner_from_dict(d['partner'])          # validates
        st = d.get('start_time')
        if st is not None and not (isinstance(st, (int, float)) and np.isfinite(st)):
            raise ValueError(f'start_time must be a number, got {st!r}')
        return d['partner'], None if st is None else float(st)

    @classmethod
    def _scenario_reason(cls, values: dict) -> str | None:
        """A ``scenario`` must parse and every ``interaction_sequence`` entry must be an
        interaction (checked before they are accepted)."""
        bad = [n for n in values['interaction_sequence'] if n and n not in INTERACTIONS]
        if bad:
            return (f'parameter interaction_sequence: {bad[0]!r} is not one of '
                    f'{", ".join(INTERACTIONS)}')
        if values['scenario']:
            try:
                cls.parse_scenario(values['scenario'])
            except ValueError as exc:
                return f'parameter scenario: {exc}'
        return None

    def _apply_params(self, changed: dict) -> None:
        """A non-empty ``scenario`` replaces the partner at once; a new ``rate_hz`` restarts
        the timer; a new ``repeat_after_s`` reschedules a pending offer. The other dynamic
        parameters are read where used (the next repetition, or the next sample)."""
        if 'rate_hz' in changed:
            self.destroy_timer(self.timer)
            self.timer = self.create_timer(1.0 / self.p['rate_hz'], self._tick)
        if 'repeat_after_s' in changed and self._repeat_at is not None:
            self._schedule_repeat()
        if changed.get('scenario'):
            self._apply_scenario(*self.parse_scenario(changed['scenario']))

    def _apply_scenario(self, desc: dict, start_time: float | None) -> None:
        self.scenario = desc
        self.wait = False
        self.partner = partner_from_dict(desc)
        self.t0 = start_time if start_time is not None else \
            now_sec(self) + self.p['start_delay_s']
        self.tracked = True
        self._publish_tracking(True)
        p = self.partner
        self.get_logger().info(
            f'scenario: {p.params.participant} {p.mode} {p.speed}'
            + (f', pause {p.pause_s:g} s' if p.pause_s else '')
            + (f', goal {np.round(p.goal, 3).tolist()}' if p.goal is not None else '')
            + f', go in {self.t0 - now_sec(self):.2f} s')

    def _new_partner(self) -> None:
        """The partner of the current repetition from the current parameters."""
        from dataclasses import replace
        p = self.p
        index, seed, delay = p['participant_index'], p['seed'], p['start_delay_s']
        person = make_participants(index + 1, seed, self.config)[index]
        if p['robot_seed'] != self._robot_seed:
            self._robot_seed = p['robot_seed']
            self.robot = RobotModel(self.muscles, seed=self._robot_seed)
        rng = np.random.default_rng([seed, 7000 + index, self.repetition])
        interaction = self.interaction_now()
        goal = None
        if self.mode == 'lead':
            g = np.asarray(p['goal_xyz'], float)
            goal = g if g.size == 3 else lead_goal(self.config, rng, interaction)
        params = replace(person, dropout_probability=float(p['dropout_probability']))
        self.partner = Partner(params, p['speed'], self.mode, goal=goal, pause_s=p['pause_s'],
                               seed=int(rng.integers(2**31)), interaction=interaction)
        self.t0 = now_sec(self) + delay
        self.tracked = True
        self._publish_tracking(True)
        waiting = ', waiting for bip_node' if self.wait_bip and self._bip_active is None else ''
        self.get_logger().info(
            f'{person.participant} {self.mode} {p["speed"]} {interaction}, '
            f'repetition {self.repetition + 1}'
            + (f', goal {np.round(goal, 3).tolist()}' if goal is not None else '')
            + f'{waiting}, go in {delay:.1f} s')

    def interaction_now(self) -> str:
        """The interaction of the current repetition: ``interaction_sequence`` entry
        ``repetition`` (cyclic) when it has one, else ``interaction``."""
        return sequence_entry(self.p['interaction_sequence'], self.repetition,
                              self.p['interaction'])

    def _publish_tracking(self, value: bool) -> None:
        self.pub_tracking.publish(Bool(data=bool(value)))
        self._tracking_sent = now_sec(self)

    def _take_bip_active(self, active: bool) -> None:
        """bip_node is up (the first message: ``wait_for_bip`` starts the go delay); an
        interaction that ended schedules the next offer (``repeat_after_s``)."""
        first, ended = self._bip_active is None, self._bip_active is True and not active
        self._bip_active = active
        if first and self.wait_bip and self.scenario is None:
            self.t0 = now_sec(self) + self.p['start_delay_s']
            self.get_logger().info(f'bip_node is active: go in {self.p["start_delay_s"]:.1f} s')
        if ended and self.scenario is None and self.p['repeat_after_s'] >= 0:
            self._schedule_repeat()

    def _schedule_repeat(self) -> None:
        self._repeat_at = now_sec(self) + self.p['repeat_after_s'] \
            if self.p['repeat_after_s'] >= 0 else None

    def _held(self) -> bool:
        """The hand stays at rest: waiting for the first restart or for bip_node."""
        return self.wait or (self.wait_bip and self._bip_active is None
                             and self.scenario is None)

    @property
    def states_accepted(self) -> int:
        return self.state_input.accepted

    def _check_state(self, msg: JointState) -> np.ndarray:
        m = self.muscles
        p = joint_values(msg.name, msg.position, m, 'pam/state',
                         lo=m.min_pa - self.state_margin, hi=m.max_pa + self.state_margin)
        return np.clip(p, m.min_pa, m.max_pa)

    def _take_state(self, p: np.ndarray) -> None:
        self._state_p = p                                   # the hand is computed per tick

    def _tick(self) -> None:
        now = now_sec(self)
        if self.wait_bip and self._bip_active is None and self.count_publishers(
                self.bip_topic) > 0:
            # bip_node is configured (its publisher exists) and latched False on activation,
            # which a volatile subscription started after it does not get
            self._take_bip_active(False)
        if now - self._tracking_sent >= STATE_REPEAT_S:
            self._publish_tracking(self.tracked)
        if self._repeat_at is not None and now >= self._repeat_at:
            self._repeat_at = None
            self.repetition += 1
            self._new_partner()
        if self._state_p is not None:
            self.robot_hand = self.robot.hand_position(self._state_p)
            self._state_p = None
        t = max(now - self.t0, 0.0) if not self._held() else 0.0
        loss_at = self.p['tracking_loss_at_s']
        if loss_at >= 0 and t >= loss_at:
            if self.tracked:
                self.tracked = False
                self._publish_tracking(False)
                self.get_logger().info('tracking lost (tracking_loss_at_s)')
            return
        y = self.partner.sample(t, self.robot_hand)
        if not np.all(np.isfinite(y)):
            return
        msg = PointStamped()
        msg.header.stamp = sec_to_stamp(now)
        msg.header.frame_id = self.p['frame_id']
        msg.point.x, msg.point.y, msg.point.z = (float(v) for v in y)
        self.pub_hand.publish(msg)
        self.rate.tick()

    def _srv_restart(self, req, resp):
        if self.scenario is not None:
            self._apply_scenario(self.scenario, None)
            resp.success, resp.message = True, \
                f'scenario again in {self.p["start_delay_s"]:.1f} s'
            return resp
        self._repeat_at = None
        if self.wait:
            self.wait = False              # the first restart starts the first reach
        else:
            self.repetition += 1
        self._new_partner()
        resp.success, resp.message = True, f'repetition {self.repetition + 1} in ' \
                                            f'{self.p["start_delay_s"]:.1f} s'
        return resp

    def _diag(self):
        return Diagnostics.OK, 'tracked' if self.tracked else 'lost', {
            'rate_hz': self.rate.rate(), 'repetition': self.repetition + 1,
            'onset_s': self.partner.onset_time if self.partner.onset_time is not None else -1.0}


def main(args=None) -> int:
    return run(SimPartner, args)


if __name__ == '__main__':
    raise SystemExit(main())
