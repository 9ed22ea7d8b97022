"""``sim_partner``: the simulated human (``bip_ros.sim.partner.Partner``) in the graph.

Publishes ``/human/right_hand`` at ``rate_hz`` (30 Hz) stamped with the node clock and
``/human/tracking`` (latched). The reach starts ``start_delay_s`` after the node starts (lead
mode, the default: the participant's own seeded end point) or, in follow mode, when the robot
hand moves; the robot hand is computed from ``/pam/state`` with ``RobotModel.hand_position``.
``/sim_partner/restart`` (Trigger) starts a new reach from rest (next repetition's seed);
with ``wait_for_restart`` the hand stays at rest until the first call (launcher, tests).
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
import time

import numpy as np
from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from bip_ros.control.validation import RateGuard, ValidationError
from bip_ros.ros.convert import now_sec, sec_to_stamp
from bip_ros.ros.declare import declare_params, muscle_set
from bip_ros.ros.diagnostics import Diagnostics, RateMeter
from bip_ros.ros.inputs import DropLog, joint_values
from bip_ros.ros.qos import LATCHED_QOS, SENSOR_QOS
from bip_ros.ros.runtime import StartupError, run
from bip_ros.params.nodes.sim_partner import SPEC
from bip_ros.sim.partner import (Partner, PartnerConfig, lead_goal, make_participants,
                                 partner_from_dict)
from bip_ros.sim.robot import RobotModel


class SimPartner(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('sim_partner', **kwargs)
        self.p = p = declare_params(self, SPEC, self._apply_params, check=self._scenario_reason)
        self.muscles = muscle_set(p)
        self.rate_hz, self.mode, self.speed = p['rate_hz'], p['mode'], p['speed']
        self.participant, self.seed = p['participant_index'], p['seed']
        self.pause_s, self.start_delay = p['pause_s'], p['start_delay_s']
        self.dropout, self.loss_at = p['dropout_probability'], p['tracking_loss_at_s']
        self.goal_param, self.wait = p['goal_xyz'], p['wait_for_restart']
        self.robot_seed, self.frame_id = p['robot_seed'], p['frame_id']
        self.state_margin, state_rate = p['state_margin_pa'], p['state_max_rate_hz']
        scenario = p['scenario']
        try:
            self.config = (PartnerConfig.load(p['config_path']) if p['config_path']
                           else PartnerConfig.from_params(p))
        except Exception as exc:  # noqa: BLE001 - ConfigError, OSError: one line
            raise StartupError(f'sim_partner config: {exc}') from None
        self.people = make_participants(self.participant + 1, self.seed, self.config)
        self.robot = RobotModel(self.muscles, seed=self.robot_seed)
        self.robot_hand = self.robot.rest_hand
        self.repetition = 0
        self.drops = DropLog(self)
        self._state_guard = RateGuard(state_rate, burst=50)
        self.states_accepted = 0
        self._state_p = None
        self.pub_hand = self.create_publisher(PointStamped, '/human/right_hand', SENSOR_QOS)
        self.pub_tracking = self.create_publisher(Bool, '/human/tracking', LATCHED_QOS)
        self.create_subscription(JointState, '/pam/state', self._on_state, SENSOR_QOS)
        self.create_service(Trigger, '~/restart', self._srv_restart)
        self.rate = RateMeter()
        self.diag = Diagnostics(self)
        self.diag.add('partner', self._diag)
        self.scenario = None
        self._new_partner()
        if scenario:
            try:
                self._apply_scenario(*self.parse_scenario(scenario))
            except ValueError as exc:
                raise StartupError(f'parameter scenario: {exc}') from None
        self.timer = self.create_timer(1.0 / self.rate_hz, self._tick)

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
        """A ``scenario`` must parse (checked before it is accepted)."""
        if values['scenario']:
            try:
                cls.parse_scenario(values['scenario'])
            except ValueError as exc:
                return f'parameter scenario: {exc}'
        return None

    def _apply_params(self, changed: dict) -> None:
        """A non-empty ``scenario`` replaces the partner at once."""
        if changed.get('scenario'):
            self._apply_scenario(*self.parse_scenario(changed['scenario']))

    def _apply_scenario(self, desc: dict, start_time: float | None) -> None:
        self.scenario = desc
        self.wait = False
        self.partner = partner_from_dict(desc)
        self.t0 = start_time if start_time is not None else now_sec(self) + self.start_delay
        self.tracked = True
        self.pub_tracking.publish(Bool(data=True))
        p = self.partner
        self.get_logger().info(
            f'scenario: {p.params.participant} {p.mode} {p.speed}'
            + (f', pause {p.pause_s:g} s' if p.pause_s else '')
            + (f', goal {np.round(p.goal, 3).tolist()}' if p.goal is not None else '')
            + f', go in {self.t0 - now_sec(self):.2f} s')

    def _new_partner(self) -> None:
        person = self.people[self.participant]
        rng = np.random.default_rng([self.seed, 7000 + self.participant, self.repetition])
        goal = None
        if self.mode == 'lead':
            g = np.asarray(self.goal_param, float)
            goal = g if g.size == 3 else lead_goal(self.config, rng)
        params = person
        if self.dropout >= 0:
            from dataclasses import replace
            params = replace(person, dropout_probability=float(self.dropout))
        self.partner = Partner(params, self.speed, self.mode, goal=goal, pause_s=self.pause_s,
                               seed=int(rng.integers(2**31)))
        self.t0 = now_sec(self) + self.start_delay
        self.tracked = True
        self.pub_tracking.publish(Bool(data=True))
        self.get_logger().info(
            f'{person.participant} {self.mode} {self.speed}, repetition {self.repetition + 1}'
            + (f', goal {np.round(goal, 3).tolist()}' if goal is not None else '')
            + f', go in {self.start_delay:.1f} s')

    def _on_state(self, msg: JointState) -> None:
        now = time.monotonic()
        topic = '/pam/state'
        if not self._state_guard.allow(now):
            self.drops.drop(topic, 'flood', 'above state_max_rate_hz', now)
            return
        m = self.muscles
        try:
            p = joint_values(msg.name, msg.position, m, topic, lo=m.min_pa - self.state_margin,
                             hi=m.max_pa + self.state_margin)
        except ValidationError as exc:
            self.drops.drop(topic, exc.reason, str(exc), now)
            return
        self._state_p = np.clip(p, m.min_pa, m.max_pa)     # the hand is computed per tick
        self.states_accepted += 1

    def _tick(self) -> None:
        now = now_sec(self)
        if self._state_p is not None:
            self.robot_hand = self.robot.hand_position(self._state_p)
            self._state_p = None
        t = max(now - self.t0, 0.0) if not self.wait else 0.0
        if self.loss_at >= 0 and t >= self.loss_at:
            if self.tracked:
                self.tracked = False
                self.pub_tracking.publish(Bool(data=False))
                self.get_logger().info('tracking lost (tracking_loss_at_s)')
            return
        y = self.partner.sample(t, self.robot_hand)
        if not np.all(np.isfinite(y)):
            return
        msg = PointStamped()
        msg.header.stamp = sec_to_stamp(now)
        msg.header.frame_id = self.frame_id
        msg.point.x, msg.point.y, msg.point.z = (float(v) for v in y)
        self.pub_hand.publish(msg)
        self.rate.tick()

    def _srv_restart(self, req, resp):
        if self.scenario is not None:
            self._apply_scenario(self.scenario, None)
            resp.success, resp.message = True, f'scenario again in {self.start_delay:.1f} s'
            return resp
        if self.wait:
            self.wait = False              # the first restart starts the first reach
        else:
            self.repetition += 1
        self._new_partner()
        resp.success, resp.message = True, f'repetition {self.repetition + 1} in ' \
                                            f'{self.start_delay:.1f} s'
        return resp

    def _diag(self):
        return Diagnostics.OK, 'tracked' if self.tracked else 'lost', {
            'rate_hz': self.rate.rate(), 'repetition': self.repetition + 1,
            'onset_s': self.partner.onset_time if self.partner.onset_time is not None else -1.0,
            'states_accepted': self.states_accepted, **self.drops.values()}


def main(args=None) -> int:
    return run(SimPartner, args)


if __name__ == '__main__':
    raise SystemExit(main())
