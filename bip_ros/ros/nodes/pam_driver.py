"""pam_driver: 500 Hz per-muscle PID pressure control behind the safety layer.

Every tick of a dedicated deadline thread (:class:`bip_ros.control.loop.DeadlineLoop`):

1. read the measured pressures (backend ``sim``: the latest valid ``/pam/sensor``; ``internal``
   / ``hardware``: ``ValveIO.read_pressures()``);
2. ``SafetySupervisor.target(reference, now)``: the latest valid ``/pam/reference`` through
   ``PressureLimiter`` (per-muscle [min, max] and rate limit), or the bounded ramp to the
   safe (rest) pressure when the reference or the measurements are stale or the e-stop is
   latched;
3. PID on the measured time step (feed-forward only while the measurements are stale);
4. ``clamp_valve`` to ``[out_min, min(out_max, max_pa)]`` per muscle (the PID's own output
   bound, so its integral does not wind up against the clamp): no valve command above a
   muscle's limit, so the muscle pressure cannot overshoot it (docs/SAFETY.md);
5. write: ``/pam/valve_command`` (``sim``) or ``ValveIO.write_valves`` (``internal``/``hardware``).

``/pam/state`` (measured Pa) is published by the loop at ``state_rate_hz``. Services ``~/estop``
latches the e-stop, ``~/reset_estop`` releases it (refused with the list of faults while any
persists). See docs/SAFETY.md and docs/VALVE_IO.md.

Lifecycle: configure opens the ValveIO (or subscribes to the sensors) and waits for one valid
measurement; activate starts the 500 Hz loop; deactivate ramps to safe and holds it closed
loop; cleanup / shutdown vent and close; an exception in any transition ends vented. The full
contract (device watchdog, use_sim_time refusal, fault reporting, subscription recovery) is in
docs/SAFETY.md, section "pam_driver in detail"; the device side is
:mod:`bip_ros.ros.driver_device`, the plant-model check of the sensor and one publisher on
``pam/sensor`` :mod:`bip_ros.ros.driver_plant`, the statuses :mod:`bip_ros.ros.driver_status`.
"""
from __future__ import annotations

import threading
import time

import numpy as np
from rclpy.lifecycle import Node as LifecycleNode
from rclpy.lifecycle import State, TransitionCallbackReturn
from rclpy.publisher import Publisher
from rclpy.service import Service
from rclpy.timer import Timer
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from bip_ros.control.limits import PressureLimiter, clamp_valve
from bip_ros.control.operator import check_token, remove_token, token_path
from bip_ros.control.loop import DeadlineLoop
from bip_ros.control.pid import PidController, PidGains
from bip_ros.control.validation import StampChecker, ValidationError
from bip_ros.control.valve_io import ValveIO, ValveIOError
from bip_ros.control.watchdog import SafetySupervisor
from bip_ros.params import ConfigError
from bip_ros.params.nodes.pam_driver import SPEC
from bip_ros.ros.clock_guard import refuse_time_source
from bip_ros.ros.commander import SingleCommander
from bip_ros.ros.convert import joint_state, now_sec, stamp_to_sec
from bip_ros.ros.declare import declare_params, muscle_set
from bip_ros.ros.diagnostics import Diagnostics
from bip_ros.ros.driver_device import DriverDevice
from bip_ros.ros.driver_plant import DriverPlant
from bip_ros.ros.driver_status import DriverStatus
from bip_ros.ros.inputs import DropLog, InputSet, joint_values
from bip_ros.ros.qos import COMMAND_QOS, RELIABLE_QOS, SENSOR_QOS, STREAM_QOS
from bip_ros.ros.operator import guard_parameters
from bip_ros.ros.runtime import StartupError, require, run
from bip_ros.ros.transitions import guard_transitions

#: run-time changes of these are operator actions (an operator token, docs/SAFETY.md)
SAFETY_PARAMS = ('kp', 'ki', 'kd', 'reference_timeout_s', 'state_timeout_s', 'ramp_time_s',
                 'recover_hold_s')
#: how often the publishers on /pam/reference are checked while active (s)
COMMANDER_CHECK_PERIOD_S = 0.1


class PamDriver(DriverDevice, DriverPlant, DriverStatus, LifecycleNode):
    """The pressure driver (module doc). ``valve_io``: a ValveIO used instead of the
    backend's own for the first configuration (tests); vented and closed like any other."""

    def __init__(self, valve_io: ValveIO | None = None, **kwargs) -> None:
        super().__init__('pam_driver', **kwargs)
        self.p = p = declare_params(self, SPEC, self._apply_params)
        refuse_time_source(self)
        self.muscles = m = muscle_set(p)
        for lo_name, hi_name in (('out_min', 'out_max'), ('sensor_min_pa', 'sensor_max_pa')):
            require(p[lo_name] < p[hi_name], f"parameters '{lo_name}' < '{hi_name}' required "
                    f'(got {p[lo_name]} and {p[hi_name]})')
        require(np.all(m.min_pa >= p['out_min']), "parameter 'out_min' must be <= every "
                'min_pressure_pa')

        self.backend = p['backend']
        self._given_valve_io = valve_io
        self.valve_io: ValveIO | None = None
        self._io_open = False           # valve_io opened and not yet vented + closed
        self.limiter: PressureLimiter | None = None
        self.supervisor: SafetySupervisor | None = None
        self.pid: PidController | None = None
        self.loop: DeadlineLoop | None = None
        self.lifecycle_state = 'unconfigured'   # + 'inactive', 'holding', 'active', 'finalized'
        self.transition_error = ''      # why the last transition failed (logged; runtime reads it)
        self._ros: dict = {}            # topics and services of the configured node

        # ---- shared state (callbacks <-> loop thread), guarded by _lock
        self._lock = threading.Lock()
        self._reset_shared_state()
        self.drops = DropLog(self)
        self.inputs = InputSet(self, self.drops)
        self._ref_stamps = StampChecker(p['max_future_s'], p['reference_max_age_s'])
        self._sensor_stamps = StampChecker(p['max_future_s'], p['sensor_max_age_s'])
        self.tick_hook = None     # tests: fn(now, target, cmd, state) from the loop thread
        self._state_period = 1.0 / p['state_rate_hz']

        self.diagnostics = Diagnostics(self, p['diagnostics_period_s'])
        self.diagnostics.add('lifecycle', self._diag_lifecycle)
        self.diagnostics.add('control loop', self._diag_loop)
        self.diagnostics.add('safety', self._diag_safety)
        self.diagnostics.add('inputs', self._diag_inputs)
        self.diagnostics.add('device watchdog', self._diag_device)
        self.diagnostics.add('sensor', self._diag_sensor)
        self.device_watchdog = 'not configured'
        self.resubscribed = 0
        self.reference_link = 'not active'
        self._resub_t: float | None = None
        # one commander; operator-only reset and safety parameters; no fatal transitions
        self.commander: SingleCommander | None = None
        self.diagnostics.add('commander', self._diag_commander)
        self.create_timer(COMMANDER_CHECK_PERIOD_S, self._check_commander)
        guard_parameters(self, SAFETY_PARAMS, self.token_path)
        guard_transitions(self)

    def _reset_shared_state(self) -> None:
        self._ref: np.ndarray | None = None
        self._meas: np.ndarray | None = None
        self._meas_new = False
        self._meas_stamp: float | None = None
        self._initialised = False
        self._closed = False
        self.last_valve_command: np.ndarray | None = None
        self.last_target: np.ndarray | None = None
        self.valve_commands_sent = 0
        self._next_state_t = 0.0

    # ------------------------------------------------------------------ parameters
    def _apply_params(self, changed: dict) -> None:
        """The dynamic parameters (gains, watchdog times) take effect at the next tick."""
        with self._lock:
            if self.supervisor is None:
                return          # not configured: configure builds with self.p
            for name, value in changed.items():
                if name in ('kp', 'ki', 'kd'):
                    getattr(self.pid, name)[:] = value
                elif name == 'reference_timeout_s':
                    self.supervisor.reference.timeout_s = value
                elif name == 'state_timeout_s':
                    self.supervisor.measured.timeout_s = value
                elif name == 'ramp_time_s':
                    self.supervisor.ramp_time_s = value
                elif name == 'recover_hold_s':
                    self.supervisor.recover_hold_s = value

    def time_to_safe_bound_s(self) -> float:
        """Upper bound from the last valid reference to the safe command (s), docs/SAFETY.md."""
        tick = 1.0 / self.p['rate_hz']
        return (self.supervisor.reference.timeout_s + 2 * tick
                + self.supervisor.time_to_safe_bound_s())

    # ------------------------------------------------------------------ lifecycle
    def on_configure(self, state: State) -> TransitionCallbackReturn:
        return self._transition('configure', self._configure, 'inactive')

    def on_activate(self, state: State) -> TransitionCallbackReturn:
        return self._transition('activate', self._activate, 'active')

    def on_deactivate(self, state: State) -> TransitionCallbackReturn:
        return self._transition('deactivate', self._deactivate, 'holding')

    def on_cleanup(self, state: State) -> TransitionCallbackReturn:
        return self._transition('cleanup', lambda: self._go_safe('cleanup'), 'unconfigured')

    def on_shutdown(self, state: State) -> TransitionCallbackReturn:
        return self._transition('shutdown', lambda: self._go_safe('shutdown'), 'finalized')

    def on_error(self, state: State) -> TransitionCallbackReturn:
        self._go_safe('error')
        self.lifecycle_state = 'unconfigured'
        return TransitionCallbackReturn.SUCCESS

    def _transition(self, name: str, body, reached: str) -> TransitionCallbackReturn:
        """Run a transition body. A refused configure (bad device, no sensor) -> FAILURE
        (unconfigured); any other exception -> ERROR, so on_error makes it safe. Either way
        the device ends vented and closed and the reason is logged (one line)."""
        try:
            body()
        except (StartupError, ValveIOError, ConfigError, FileNotFoundError) as exc:
            self._refused(name, str(exc))
            if name == 'configure':
                return TransitionCallbackReturn.FAILURE
            return TransitionCallbackReturn.ERROR
        except Exception as exc:  # noqa: BLE001 - any failure ends in the safe state
            self._refused(name, f'{type(exc).__name__}: {exc}')
            return TransitionCallbackReturn.ERROR
        self.transition_error = ''
        self.lifecycle_state = reached
        return TransitionCallbackReturn.SUCCESS

    def _refused(self, name: str, why: str) -> None:
        line = why.splitlines()[0] if why else 'failed'
        self.transition_error = line
        self.get_logger().error(f'{name} failed: {line}; valves vented')
        self._go_safe(name)
        self.lifecycle_state = 'unconfigured'

    def _configure(self) -> None:
        p, m = self.p, self.muscles
        try:
            self.limiter = PressureLimiter(m.min_pa, m.max_pa, m.max_rate_pa_s, m.rest_pa,
                                           max_dt_s=max(0.05, 2.0 / p['rate_hz']))
            self.supervisor = SafetySupervisor(
                self.limiter, p['reference_timeout_s'], p['state_timeout_s'], p['ramp_time_s'],
                p['recover_hold_s'], overpressure_pa=m.max_pa + p['overpressure_margin_pa'],
                overpressure_samples=int(p['overpressure_samples']))
            self.pid = PidController.for_muscles(PidGains.from_params(p), m.max_pa)
            self.valve_lo, self.valve_hi = self.pid.valve_lo, self.pid.valve_hi
        except ValueError as exc:
            raise StartupError(f'pam_driver: {exc}') from None
        with self._lock:
            self._reset_shared_state()
        self.valve_io = self._open_valve_io()
        self._io_open = self.valve_io is not None
        self._arm_device_watchdog()
        self._configure_sensor_trust()
        ros = self._ros
        ros['state_pub'] = self.create_publisher(JointState, 'pam/state', STREAM_QOS)
        if self.backend == 'sim' or p['publish_valve_command']:
            ros['valve_pub'] = self.create_publisher(JointState, 'pam/valve_command',
                                                     COMMAND_QOS)
        if self.backend == 'sim':
            self.sensor_input = self.inputs.subscribe(
                JointState, 'pam/sensor', SENSOR_QOS, validate=self._check_sensor,
                deliver=self._take_sensor, max_rate_hz=p['sensor_max_rate_hz'], burst=50,
                flood_text='above sensor_max_rate_hz')
            ros['sensor_sub'] = self.sensor_input.subscription
        ros['estop'] = self.create_service(Trigger, '~/estop', self._on_estop)
        ros['reset_estop'] = self.create_service(Trigger, '~/reset_estop', self._on_reset_estop)
        self.loop = DeadlineLoop(1.0 / p['rate_hz'], self._tick,
                                 max_late_periods=p['max_late_periods'], name='pam_driver-500Hz',
                                 on_error=self._on_loop_error)
        self._check_sensors()
        self.get_logger().info(
            f'pam_driver: backend {self.backend}, {m.n} muscles, {p["rate_hz"]:g} Hz; time to '
            f'safe <= {self.time_to_safe_bound_s():.3f} s after the last reference')

    @property
    def state_pub(self):
        return self._ros.get('state_pub')

    @property
    def valve_pub(self):
        return self._ros.get('valve_pub')

    def _activate(self) -> None:
        with self._lock:
            self._ref = None
            self.supervisor.reference.reset()     # follow only references from now on
        self._subscribe_reference()
        self._resub_t = time.monotonic()
        self.reference_link = 'subscribed'
        if 'link_timer' not in self._ros:
            self._ros['link_timer'] = self.create_timer(
                max(0.05, self.p['reference_resubscribe_s'] / 4.0), self._check_reference_link)
        if not self.loop.running:
            self.loop.start()

    def _subscribe_reference(self) -> None:
        self.reference_input = self.inputs.subscribe(
            JointState, 'pam/reference', RELIABLE_QOS, validate=self._check_reference,
            deliver=self._take_reference, max_rate_hz=self.p['reference_max_rate_hz'], burst=5,
            flood_text='above reference_max_rate_hz')
        self._ros['reference_sub'] = self.reference_input.subscription
        self.commander = SingleCommander(self, self.reference_input.subscription.topic_name)

    def _check_reference_link(self) -> None:
        """Active and the reference stale for ``reference_resubscribe_s``: if someone
        publishes, destroy and recreate the subscription (a reliable subscription that
        stopped delivering after a stall); if nobody does, say so. At most once a period."""
        if self.lifecycle_state != 'active' or 'reference_sub' not in self._ros:
            return
        now, period = time.monotonic(), float(self.p['reference_resubscribe_s'])
        with self._lock:
            age = self.supervisor.reference.age(now)
        if age <= period:
            self.reference_link = 'ok'
            return
        if self._resub_t is not None and now - self._resub_t < period:
            return
        sub = self._ros['reference_sub']
        topic = sub.topic_name
        publishers = self.count_publishers(topic)
        self._resub_t = now
        if publishers == 0:
            self.reference_link = (f'cannot recover: no publisher on {topic} (stale '
                                   f'{age:.1f} s)')
            return
        self._ros.pop('reference_sub')
        self.destroy_subscription(sub)
        self._subscribe_reference()
        self.resubscribed += 1
        self.reference_link = (f'resubscribed {topic} ({self.resubscribed}x) after {age:.1f} s '
                               f'stale with {publishers} publisher(s)')
        self.get_logger().warning(self.reference_link)

    def _deactivate(self) -> None:
        self.commander = None
        sub = self._ros.pop('reference_sub', None)
        if sub is not None:
            self.destroy_subscription(sub)
        timer = self._ros.pop('link_timer', None)
        if timer is not None:
            self.destroy_timer(timer)
        self.reference_link = 'not active'
        with self._lock:
            self._ref = None
            self.supervisor.reference.reset()     # stale now: the supervisor ramps to safe
        # No waiting here: with backend sim the measurements arrive through this executor,
        # so blocking it would turn the closed-loop ramp into a feed-forward one.
        self.get_logger().info(f'deactivated: ramping to the safe pressure (<= '
                               f'{self.supervisor.time_to_safe_bound_s():.2f} s), then holding')

    def _wait_safe(self, timeout_s: float) -> bool:
        """Wait while the running loop ramps to the safe pressure; whether it got there."""
        deadline = time.monotonic() + timeout_s
        while self.loop is not None and self.loop.running and self._initialised:
            if np.allclose(self.limiter.output, self.limiter.safe_pa, atol=1.0):
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.01)
        return True

    def _go_safe(self, reason: str) -> None:
        """Latch the e-stop, let a running loop ramp to safe (at most shutdown_timeout_s), stop
        it, vent and close the device, destroy topics and services. Idempotent, never raises."""
        if self.supervisor is not None:
            with self._lock:
                self.supervisor.trigger_estop(reason)
        if self.loop is not None:
            self._wait_safe(self.p['shutdown_timeout_s'])
            self.loop.stop()
        self._closed = True
        self._given_valve_io = None     # a given ValveIO serves one configuration
        if self._io_open:
            self._io_open = False
            for step in (self.valve_io.vent, self.valve_io.close):
                try:
                    step()
                except Exception as exc:  # noqa: BLE001 - keep going: close after vent
                    self.get_logger().error(f'valve_io {step.__name__}() failed: {exc}')
        for entity in self._ros.values():
            destroy = (self.destroy_publisher if isinstance(entity, Publisher) else
                       self.destroy_service if isinstance(entity, Service) else
                       self.destroy_timer if isinstance(entity, Timer) else
                       self.destroy_subscription)
            try:
                destroy(entity)
            except Exception:  # noqa: BLE001 - the context may be gone at exit
                pass
        self._ros.clear()

    # ------------------------------------------------------------------ inputs
    def _check_reference(self, msg: JointState) -> np.ndarray:
        fault = self._check_commander()
        if fault:
            raise ValidationError('commander', fault)
        vals = joint_values(msg.name, msg.position, self.muscles, 'pam/reference',
                            lo=self.muscles.min_pa, hi=self.muscles.max_pa)
        self._ref_stamps.check(stamp_to_sec(msg.header.stamp), now_sec(self))
        return vals

    def _take_reference(self, vals: np.ndarray) -> None:
        with self._lock:
            self._ref = vals
            self.supervisor.feed_reference(time.monotonic())

    def _check_sensor(self, msg: JointState) -> np.ndarray:
        self._sensor_publishers_ok()
        vals = joint_values(msg.name, msg.position, self.muscles, 'pam/sensor',
                            lo=self.p['sensor_min_pa'], hi=self.p['sensor_max_pa'])
        self._sensor_stamps.check(stamp_to_sec(msg.header.stamp), now_sec(self))
        return vals

    def _take_sensor(self, vals: np.ndarray) -> None:
        self._accept_measurement(time.monotonic(), vals)

    def _accept_measurement(self, now: float, vals: np.ndarray) -> None:
        with self._lock:
            self._meas = vals
            self._meas_new = True
            self.supervisor.feed_state(now, vals)

    # ------------------------------------------------------------------ services
    def _on_estop(self, request, response):
        with self._lock:
            self.supervisor.trigger_estop('estop service')
        self.get_logger().warning('e-stop latched (service)')
        response.success = True
        response.message = 'e-stop latched; ramping to safe pressure'
        silent = self._loop_silent_s()
        if silent > 0.0:
            response.message = (f'e-stop latched, but the control loop has not ticked for '
                                f'{silent:.1f} s: only the device watchdog acts')
        return response

    def token_path(self):
        """The operator token file (``operator_token_path``, control/operator.py)."""
        return token_path(self.p['operator_token_path'])

    def _check_commander(self) -> str | None:
        """While active: more than one publisher on /pam/reference latches the e-stop (the
        supervisor ramps to safe); returns the fault or None."""
        commander = self.commander
        if commander is None or self.supervisor is None:
            return None
        was = commander.fault
        fault = commander.check()
        if fault and not was:
            with self._lock:
                self._ref = None
                self.supervisor.trigger_estop(f'second commander: {fault}')
            self.get_logger().error(f'e-stop latched: {fault}')
        return fault

    def _on_reset_estop(self, request, response):
        fault = self._check_commander() or self._check_sensor_commander()
        token_ok, why = check_token(self.token_path())
        if fault:
            ok, text = False, f'reset refused: {fault}'
        elif not token_ok:
            ok, text = False, (f'reset refused: an operator action: run `bip-ros operator '
                               f'reset-estop` on the robot PC ({why})')
        else:
            with self._lock:
                ok, text = self.supervisor.reset_estop(time.monotonic())
            if ok:
                remove_token(self.token_path())     # one reset per token
                self._trust_sensor_again()
                if self.commander is not None:
                    self.commander.faults_seen, self.commander.first_fault = 0, None
        if ok:
            self.get_logger().info(text)
        else:
            self.get_logger().warning(text)
        response.success = bool(ok)
        response.message = text
        return response

    # ------------------------------------------------------------------ the 500 Hz tick
    def _on_loop_error(self, exc: BaseException) -> None:
        self.drops.drop('loop', 'exception', f'{type(exc).__name__}: {exc}', time.monotonic())

    def _tick(self, now: float, dt: float) -> None:
        if self.valve_io is not None:
            self._read_device(now)
        with self._lock:
            # read the clock under the lock: a reference or measurement fed by a callback
            # after the loop woke up would otherwise be "from the future" (negative age, read
            # as stale: a spurious trip on a loaded machine)
            now = time.monotonic()
            meas = self._meas
            if meas is None:
                return          # nothing measured yet: send nothing
            if not self._initialised:
                self.limiter.reset(np.clip(meas, self.muscles.min_pa, self.muscles.max_pa))
                self.pid.reset(command=self.limiter.output)
                self._initialised = True
            self._reseed_after_stall(now, dt, meas, self._meas_new)
            target, state = self.supervisor.target(self._ref, now)
            fresh = not self.supervisor.measured.stale(now) and self.sensor_distrusted is None
            meas_new, self._meas_new = self._meas_new, False
            if fresh:
                cmd = self.pid.step(target, meas, dt)
            else:
                cmd = target            # measurements stale: feed-forward to the safe ramp
                self.pid.reset(command=target)
        cmd = clamp_valve(cmd, self.valve_lo, self.valve_hi)
        self._check_plant(cmd, meas, dt, meas_new)
        if self._closed:
            return
        if self.valve_io is not None:
            try:
                self.valve_io.write_valves(cmd)
            except ValveIOError as exc:
                self.drops.drop('valve_io', 'device', str(exc), now)
        if self.valve_pub is not None:
            self._publish(self.valve_pub, cmd)
        self.valve_commands_sent += 1
        self.last_valve_command = cmd
        self.last_target = target
        if meas_new and now >= self._next_state_t and self._state_honest():
            self._next_state_t += self._state_period
            if self._next_state_t < now:      # fell behind (stall): restart the schedule
                self._next_state_t = now
            self._publish(self.state_pub, meas)
        hook = self.tick_hook
        if hook is not None:
            hook(now, target, cmd, state)

    def _publish(self, pub, values) -> None:
        try:
            pub.publish(joint_state(self.muscles.names, values,
                                           self.get_clock().now().to_msg()))
        except Exception as exc:  # noqa: BLE001 - context shut down under us
            self.drops.drop('publish', 'error', str(exc), time.monotonic())

    # ------------------------------------------------------------------ shutdown
    def close(self) -> None:
        """The shutdown transition (``run()`` calls it at exit): ramp to safe (bounded), stop
        the loop and valve commands, vent, close the device. Idempotent."""
        if self.lifecycle_state == 'finalized':
            return
        try:
            self.trigger_shutdown()
        except Exception as exc:  # noqa: BLE001 - the context may be gone: still go safe
            self.get_logger().warning(f'shutdown transition failed ({exc}); going safe')
        self._go_safe('shutdown')
        self.lifecycle_state = 'finalized'


def main(args=None) -> int:
    return run(PamDriver, args)


if __name__ == '__main__':
    raise SystemExit(main())
