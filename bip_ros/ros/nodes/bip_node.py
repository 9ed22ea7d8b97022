"""``bip_node``: the BIP filter in the graph (lifecycle node).

Every ``/human/right_hand`` observation that passes validation is assimilated as it arrives
(``dt`` from the message stamps); ``/bip/phase`` is published with each update and
``/bip/trajectory`` (the predicted pressures from the current phase, plus ``lookahead_s``, to
phase 1, one point every ``trajectory_dt`` s) at ``publish_rate_hz`` or after every
observation (``publish_on_observation``). The rate is paced from the observations themselves
(:class:`~bip_ros.control.loop.Pacer`: the observation that falls due is published at once, so
the latency is the update's, not the phase of a timer against the hand stream); a timer at the
same rate publishes a fresh estimate only when no observation came for half a period.

Interaction logic (``/bip/active``, latched): :mod:`bip_ros.core.interaction`, the rules the
simulator's closed loop runs too. Idle: an interaction starts when the hand moves more than
``start_threshold_m`` from its initial position, or on ``/bip_node/start``; the filter is
reset and first fed the observations of the last ``pre_start_s`` s. It ends (active False)
when tracking is lost (``/human/tracking`` False, or no valid hand for
``tracking_timeout_s``), on ``/bip_node/reset``, when the phase reaches ``end_phase`` and the
hand has stayed within ``still_radius_m`` for ``end_still_s``, after ``max_duration_s``, or
when the phase advanced less than ``stall_min_progress`` in ``stall_timeout_s``.

Lifecycle: configure loads the model (``model_path``) and checks it against the muscle set;
publishers, subscriptions, services and timers are created there and destroyed on
cleanup/shutdown. The node does not drive its own transitions: ``ros.runtime.run`` (plain
``ros2 run``, the launch file) brings it to active when ``autostart`` is true (the default);
otherwise a lifecycle manager or ``ros2 lifecycle set`` does.
"""
from __future__ import annotations

import collections
import time
from pathlib import Path

import numpy as np
from geometry_msgs.msg import PointStamped
from sensor_msgs.msg import JointState
from rclpy.lifecycle import Node as LifecycleNode
from rclpy.lifecycle import State, TransitionCallbackReturn
from rclpy.publisher import Publisher
from std_msgs.msg import Bool, Float64MultiArray, MultiArrayDimension
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from bip_ros import paths
from bip_ros.control.loop import Pacer
from bip_ros.control.validation import RateGuard, StampChecker, ValidationError, check_vector
from bip_ros.core.feasible import ReachableSet
from bip_ros.core.filters import start_intervals, update_interval
from bip_ros.core.interaction import Event, Interaction, InteractionConfig, Reason
from bip_ros.core.shaping import TrajectoryShaper
from bip_ros.params.nodes.bip_node import SPEC
from bip_ros.ros.convert import TrajectoryBuilder, now_sec, phase_state, stamp_to_sec
from bip_ros.ros.declare import declare_params, muscle_set
from bip_ros.ros.diagnostics import Diagnostics, RateMeter, inputs_status
from bip_ros.ros.inputs import DropLog, InputSet, bool_data
from bip_ros.ros.qos import COMMAND_QOS, LATCHED_QOS, RELIABLE_QOS, SENSOR_QOS, STATE_SUB_QOS
from bip_ros.ros.runtime import run
from bip_ros.ros.transitions import guard_transitions

PHASE_LABELS = ('phase', 'phase_velocity', 'phase_std', 'phase_velocity_std')


def check_workspace(values: dict) -> str | None:
    """The workspace box must be non-empty: min < max on every axis (a cross check at start-up
    and on every change; each list's length and range is checked by the spec)."""
    lo, hi = values['workspace_min_xyz'], values['workspace_max_xyz']
    if len(lo) == len(hi) and all(a < b for a, b in zip(lo, hi)):
        return None
    return (f"parameters 'workspace_min_xyz' < 'workspace_max_xyz' required on every axis "
            f'(got {list(lo)} and {list(hi)})')


def phase_message(values) -> Float64MultiArray:
    """The deprecated ``bip/phase_array`` layout (four values, labels packed in one
    dimension label); ``bip/phase`` is :func:`bip_ros.ros.convert.phase_state`."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label='|'.join(PHASE_LABELS), size=4, stride=4)]
    msg.data = [float(v) for v in values]
    return msg


class BipNode(LifecycleNode):
    def __init__(self, **kwargs) -> None:
        super().__init__('bip_node', **kwargs)
        self.p = p = declare_params(self, SPEC, self._apply_params, check=check_workspace)
        self.muscles = muscle_set(p)
        self.names_list = list(self.muscles.names)
        guard_transitions(self)         # an invalid transition is refused, not fatal
        self.model = None
        self.filter = None
        self.transition_error = ''      # why the last transition failed (logged; runtime reads it)
        self._entities: list = []
        self._active_lc = False
        self.pub_traj = None
        self.pub_interaction = None
        self._hand_stamp_msg = None
        self.drops = DropLog(self)
        self.inputs = InputSet(self, self.drops)
        self.hand_rate = RateMeter()
        self.traj_rate = RateMeter()
        self._build_times = collections.deque(maxlen=500)
        self.pacer = Pacer(1.0 / float(self.p['publish_rate_hz']))
        self.interactions = 0
        self._reset_interaction_state()

    # ------------------------------------------------------------------ params
    def _apply_params(self, changed: dict) -> None:
        """Every writable parameter applies at once: most are read from ``self.p`` as used; a
        new rate restarts the timer; the input checks and the filter noise are rebuilt."""
        if self._active_lc and 'publish_rate_hz' in changed:
            self._make_publish_timer()
        self.interaction.update_config(InteractionConfig.from_mapping(self.p))
        if self.filter is None:         # unconfigured: configure reads self.p
            return
        self._make_input_checks()
        if 'max_rate_hz' in changed:
            self.hand_input.guard = RateGuard(float(self.p['max_rate_hz']), 30)
            self.hand_input.flood_text = f'more than {self.p["max_rate_hz"]} msg/s'
        if changed.keys() & {'phase_accel_noise', 'measurement_noise_scale'}:
            set_noise = getattr(self.filter, 'set_noise', None)
            if set_noise is not None:
                set_noise(self.p['phase_accel_noise'], self.p['measurement_noise_scale'])
            elif not self.active:       # a filter without it (eBIP): a new one, idle
                from bip_ros.core.filters import make_filter
                kind, cfg = self._filter_config()
                self.filter = make_filter(self.model, kind, **cfg)

    def _filter_config(self) -> tuple[str, dict]:
        """The filter kind and its settings from the parameters."""
        kind = str(self.p['filter'])
        cfg = dict(phase_accel_noise=float(self.p['phase_accel_noise']),
                   measurement_noise_scale=float(self.p['measurement_noise_scale']),
                   stillness_false_alarm=float(self.p['stillness_false_alarm']),
                   max_rollout_samples=int(self.p['max_trajectory_points']))
        if kind == 'ebip':
            cfg.update(ensemble_size=int(self.p['ensemble_size']), seed=int(self.p['seed']))
        return kind, cfg

    def _make_input_checks(self) -> None:
        """The hand stamp checker and workspace box from the current parameters."""
        self.stamps = StampChecker(float(self.p['max_future_s']), float(self.p['max_age_s']))
        self.lo = np.asarray(self.p['workspace_min_xyz'], float)
        self.hi = np.asarray(self.p['workspace_max_xyz'], float)

    # ------------------------------------------------------------------ lifecycle
    def on_configure(self, state: State) -> TransitionCallbackReturn:
        from bip_ros.core.model import ModelError
        from bip_ros.ros.recognition import load_filter
        path = Path(self.p['model_path']) if self.p['model_path'] else paths.default_model_path()
        try:
            kind, cfg = self._filter_config()
            model, filt = load_filter(path, self.p, kind, cfg, list(self.muscles.names))
        except (ModelError, FileNotFoundError, OSError, ValueError) as exc:
            line = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            self.transition_error = line if line.startswith(str(path)) else f'{path}: {line}'
            self.get_logger().error(f'configure refused: {self.transition_error}')
            return TransitionCallbackReturn.FAILURE
        self.transition_error = ''
        self.model, self.filter = model, filt
        self._make_input_checks()
        self.hand_input = self.inputs.add(
            self.resolve_topic_name('human/right_hand'), self._check_hand, self._take_hand,
            max_rate_hz=float(self.p['max_rate_hz']), burst=30, clock=lambda: now_sec(self),
            flood_text=f'more than {self.p["max_rate_hz"]} msg/s')
        self.tracking_input = self.inputs.add(self.resolve_topic_name('human/tracking'),
                                              bool_data, self._take_tracking)
        self.builder = TrajectoryBuilder(self.muscles.names)
        self.std_builder = TrajectoryBuilder(self.muscles.names)   # its own points (reused)
        self.pub_traj = self.create_lifecycle_publisher(JointTrajectory, 'bip/trajectory',
                                                        COMMAND_QOS)
        self.pub_traj_std = self.create_lifecycle_publisher(JointTrajectory, 'bip/trajectory_std',
                                                            RELIABLE_QOS)
        self.shaper = self._make_shaper(model)
        self.sub_reference = None
        if self.shaper.tolerance_pa > 0:     # where the robot is: the anchor's check
            self.sub_reference = self.create_subscription(
                JointState, 'pam/reference', self._on_reference, RELIABLE_QOS)
        self.pub_phase = self.create_lifecycle_publisher(JointState, 'bip/phase', RELIABLE_QOS)
        self.pub_phase_array = self.create_lifecycle_publisher(   # deprecated layout
            Float64MultiArray, 'bip/phase_array', RELIABLE_QOS)
        self.pub_active = self.create_lifecycle_publisher(Bool, 'bip/active', LATCHED_QOS)
        self.pub_interaction = (self.create_lifecycle_publisher(
            JointState, 'bip/interaction', RELIABLE_QOS) if hasattr(filt, 'ready') else None)
        self.sub_hand = self.create_subscription(PointStamped, 'human/right_hand', self._on_hand,
                                                 SENSOR_QOS)
        self.sub_tracking = self.create_subscription(Bool, 'human/tracking', self._on_tracking,
                                                     STATE_SUB_QOS)
        self.srv_start = self.create_service(Trigger, '~/start', self._srv_start)
        self.srv_reset = self.create_service(Trigger, '~/reset', self._srv_reset)
        self.supervise_timer = self.create_timer(0.05, self._supervise)
        self.pub_timer = None
        self.diag = Diagnostics(self)
        self.diag.add('inputs', self._diag_input)
        self.diag.add('filter', self._diag_filter)
        self.get_logger().info(
            f'model {path.name}: {model.n_demos} demos, {len(model.controlled_idx)} muscles; '
            f'trajectory every {1.0 / self.p["publish_rate_hz"]:.3g} s'
            f'{" and per observation" if self.p["publish_on_observation"] else ""}, '
            f'dt {self.p["trajectory_dt"]} s, <= {self.p["max_trajectory_points"]} points')
        return TransitionCallbackReturn.SUCCESS

    def _destroy_entities(self) -> None:
        if getattr(self, 'pub_traj', None) is None:
            return
        for pub in (self.pub_traj, self.pub_traj_std, self.pub_phase, self.pub_phase_array,
                    self.pub_active, self.pub_interaction):
            if pub is not None:
                self.destroy_lifecycle_publisher(pub)
        self.destroy_subscription(self.sub_hand)
        self.destroy_subscription(self.sub_tracking)
        if self.sub_reference is not None:
            self.destroy_subscription(self.sub_reference)
            self.sub_reference = None
        self.destroy_service(self.srv_start)
        self.destroy_service(self.srv_reset)
        self.destroy_timer(self.supervise_timer)
        if self.pub_timer is not None:
            self.destroy_timer(self.pub_timer)
            self.pub_timer = None
        self.diag.destroy()
        self.pub_traj = None

    def on_cleanup(self, state: State) -> TransitionCallbackReturn:
        self._destroy_entities()
        self.model = self.filter = None
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: State) -> TransitionCallbackReturn:
        self._clear_active()
        self._destroy_entities()
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: State) -> TransitionCallbackReturn:
        ret = super().on_activate(state)
        self._active_lc = True
        self._make_publish_timer()
        self._reset_interaction_state()
        self._publish_active(False, force=True)
        return ret

    def on_deactivate(self, state: State) -> TransitionCallbackReturn:
        self._apply(self.interaction.reset(now_sec(self), Reason.DEACTIVATED))
        self._active_lc = False
        if self.pub_timer is not None:
            self.destroy_timer(self.pub_timer)
            self.pub_timer = None
        return super().on_deactivate(state)

    def _make_publish_timer(self) -> None:
        if self.pub_timer is not None:
            self.destroy_timer(self.pub_timer)
        self.pacer = Pacer(1.0 / float(self.p['publish_rate_hz']))
        self.pub_timer = self.create_timer(1.0 / float(self.p['publish_rate_hz']),
                                           self._on_publish_timer)

    # ------------------------------------------------------------------ interaction state
    def _reset_interaction_state(self) -> None:
        self.interaction = Interaction(InteractionConfig.from_mapping(self.p))
        self._active_published = None
        self.last_stamp = None          # stamp of the last accepted observation
        self.fresh = False              # an observation since the last trajectory
        self._obs_mono = -np.inf        # time.monotonic() of the last assimilated observation
        if getattr(self, 'pacer', None) is not None:
            self.pacer.reset()

    @property
    def active(self) -> bool:
        """An interaction is running."""
        return self.interaction.active

    def _publish_active(self, value: bool, force: bool = False) -> None:
        if force or self._active_published != value:
            self._active_published = value
            if self.pub_traj is not None:
                self.pub_active.publish(Bool(data=bool(value)))

    def _apply(self, ev: Event | None) -> None:
        """Act on an interaction event: a start resets the filter and assimilates the
        pre-start observations; either publishes ``/bip/active`` and logs one line."""
        if ev is None:
            return
        if ev.ended:
            self._publish_active(False)
            self.get_logger().info(f'interaction {self.interactions} ended ({ev.reason.value}: '
                                   f'{ev.detail}) at phase {self.filter.phase:.3f}')
            return
        self.filter.reset()
        self.shaper.reset()             # the first trajectory starts from rest
        self.interactions += 1
        for _, y, dt in start_intervals(ev.samples, self.model.sample_rate_hz):
            self.filter.assimilate(np.asarray(y, float), dt)
        self._publish_active(True)
        self.get_logger().info(f'interaction {self.interactions} started ({ev.detail}; '
                               f'{len(ev.samples)} earlier samples)')
        if ev.samples:
            self._publish_phase()

    def _make_shaper(self, model) -> TrajectoryShaper:
        """The feasibility projection; its reference check leads by the median of the lag the
        smoother compensates (the model's ``control_lag``, else the plant model's)."""
        from bip_ros.sim.lag_id import resolve_lag
        tol = float(self.p['reference_anchor_tolerance_pa'])
        lead = float(np.median(resolve_lag(model, self.muscles).lead_s)) if tol > 0 else 0.0
        return TrajectoryShaper(ReachableSet.load(self.muscles), self.muscles.rest_pa,
                                lead_s=lead, tolerance_pa=tol)

    # ------------------------------------------------------------------ inputs
    def _on_reference(self, msg: JointState) -> None:
        """``/pam/reference`` (the smoother's output) for the anchor check; another muscle
        order or length is ignored."""
        if list(msg.name) == self.names_list and len(msg.position) == self.muscles.n:
            self.shaper.observe_reference(stamp_to_sec(msg.header.stamp),
                                          np.asarray(msg.position, float))

    @property
    def accepted(self) -> int:
        """Hand positions accepted so far."""
        return self.inputs.accepted('human/right_hand')

    def _on_hand(self, msg: PointStamped) -> None:
        if self._active_lc:             # inactive: ignored, not counted
            self.hand_input(msg)

    def _check_hand(self, msg: PointStamped) -> tuple[float, np.ndarray, object]:
        frame = msg.header.frame_id
        if frame and self.p['frame_id'] and frame != self.p['frame_id']:
            raise ValidationError('frame', f'frame {frame!r}, expected {self.p["frame_id"]!r}')
        y = check_vector((msg.point.x, msg.point.y, msg.point.z), 3, 'hand', self.lo, self.hi)
        stamp = self.stamps.check(stamp_to_sec(msg.header.stamp), now_sec(self))
        return stamp, y, msg.header.stamp

    def _take_hand(self, hand) -> None:
        stamp, y, stamp_msg = hand
        now = now_sec(self)
        self.hand_rate.tick()
        dt = stamp - self.last_stamp if self.last_stamp is not None else None
        self.last_stamp = stamp
        self._hand_stamp_msg = stamp_msg
        self._observe(stamp, y, now, dt)

    def _observe(self, stamp: float, y: np.ndarray, now: float, dt: float | None) -> None:
        """A valid hand observation through the interaction rules (and the filter)."""
        it = self.interaction
        if not (it.active and it.tracking):
            self._apply(it.observe(stamp, y, now=now))
            return
        self.filter.assimilate(y, update_interval(dt))
        self._publish_phase()
        self.fresh = True
        self._apply(it.observe(stamp, y, self.filter.phase, now=now))
        self._obs_mono = time.monotonic()
        if it.active and (self.p['publish_on_observation'] or self.pacer.due(self._obs_mono)):
            self._publish_trajectory()

    def _on_tracking(self, msg: Bool) -> None:
        self.tracking_input(msg)

    def _take_tracking(self, tracking: bool) -> None:
        self._apply(self.interaction.set_tracking(tracking, now_sec(self)))

    def _supervise(self) -> None:
        if self._active_lc:
            self._apply(self.interaction.tick(now_sec(self)))

    # ------------------------------------------------------------------ outputs
    def _publish_phase(self) -> None:
        f = self.filter
        values = (f.phase, f.phase_velocity, f.phase_std, f.phase_velocity_std)
        stamp = self._hand_stamp_msg if self._hand_stamp_msg is not None else \
            self.get_clock().now().to_msg()
        self.pub_phase.publish(phase_state(*values, stamp))
        self.pub_phase_array.publish(phase_message(values))
        if self.pub_interaction is not None:    # several primitives: their probabilities
            from bip_ros.ros.recognition import interaction_message
            self.pub_interaction.publish(interaction_message(f, stamp))

    def _on_publish_timer(self) -> None:
        """The fallback: a fresh estimate that no observation published (the hand stream
        stopped or thinned out right after it)."""
        now = time.monotonic()
        if (self.active and self.fresh and not self.p['publish_on_observation']
                and self.pacer.due(now) and now - self._obs_mono >= 0.5 * self.pacer.period_s):
            self._publish_trajectory()

    def build_trajectory(self, stamp) -> tuple[JointTrajectory, JointTrajectory | None]:
        """The rollout from the current phase to 1 as a JointTrajectory stamped ``stamp`` and,
        with ``feasible_trajectory``, its projection onto the reachable set + the std one."""
        feasible = bool(self.p['feasible_trajectory'])
        r = self.filter.rollout(time_step=float(self.p['trajectory_dt']),
                                lookahead_s=float(self.p['lookahead_s']), with_std=feasible)
        n = min(len(r.times), int(self.p['max_trajectory_points']))
        pos = np.clip(r.controlled[:n], self.muscles.min_pa, self.muscles.max_pa)
        if not feasible:
            return self.builder.build(r.times[:n], pos, stamp), None
        t_stamp = stamp_to_sec(stamp) if stamp is not None else now_sec(self)
        pos, std = self.shaper(t_stamp, r.times[:n], r.controlled[:n],
                               None if r.controlled_std is None else r.controlled_std[:n])
        return (self.builder.build(r.times[:n], pos, stamp),
                None if std is None else self.std_builder.build(r.times[:n], std, stamp))

    def _publish_trajectory(self) -> None:
        if not getattr(self.filter, 'ready', True):   # no primitive committed: hold rest
            return
        t0 = time.perf_counter()
        # stamped with the last observation's stamp: the rollout's times count from it
        msg, std = self.build_trajectory(self._hand_stamp_msg)
        self.pub_traj.publish(msg)
        if std is not None:
            self.pub_traj_std.publish(std)
        self._build_times.append((time.perf_counter() - t0) * 1e3)
        self.traj_rate.tick()
        self.pacer.sent(time.monotonic())
        self.fresh = False

    # ------------------------------------------------------------------ services
    def _srv_start(self, req, resp):
        if not self._active_lc:
            resp.success, resp.message = False, 'bip_node is not active'
        elif self.active:
            resp.success, resp.message = False, 'an interaction is running already'
        elif not self.interaction.tracking:
            resp.success, resp.message = False, 'tracking lost (/human/tracking False)'
        else:
            self._apply(self.interaction.request_start(now_sec(self)))
            resp.success, resp.message = True, f'interaction {self.interactions} started'
        return resp

    def _srv_reset(self, req, resp):
        self._apply(self.interaction.reset(now_sec(self)))
        if self.filter is not None:
            self.filter.reset()
        resp.success, resp.message = True, 'reset; waiting for the next interaction'
        return resp

    # ------------------------------------------------------------------ diagnostics
    def _diag_input(self):
        return inputs_status(self.inputs, hand_rate_hz=self.hand_rate.rate())

    def _diag_filter(self):
        f = self.filter
        b = np.array(self._build_times) if self._build_times else np.zeros(1)
        last = self.interaction.last_event
        return Diagnostics.OK, 'active' if self.active else 'idle', {
            'active': self.active, 'interactions': self.interactions,
            'last_event': f'{last.kind.value}: {last.reason.value}' if last else 'none',
            'phase': f.phase, 'phase_velocity': f.phase_velocity,
            'trajectory_rate_hz': self.traj_rate.rate(),
            'trajectory_ms_p50': float(np.percentile(b, 50)),
            'trajectory_ms_p99': float(np.percentile(b, 99)),
            'reanchored': self.shaper.reanchored}

    def _clear_active(self) -> None:
        """Publish ``/bip/active`` False (latched) before the publisher goes, so no subscriber
        is left believing an interaction runs."""
        if getattr(self, 'pub_traj', None) is None or not self.context.ok():
            return
        try:
            # past the lifecycle publisher's enable check: also from inactive (never True
            # there, but a late subscriber then still reads False)
            Publisher.publish(self.pub_active, Bool(data=False))
            self._active_published = False
        except Exception:  # noqa: BLE001 - shutting down anyway
            pass

    def close(self) -> None:
        """Called by run() at exit."""
        if getattr(self, 'pub_traj', None) is not None:
            self._clear_active()
            self._destroy_entities()


def main(args=None) -> int:
    return run(BipNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
