"""``trajectory_player``: plays one trajectory of a library as ``/pam/reference`` (lifecycle).

For demonstrations (issue 12; the paper's 12 open-loop trajectories): the robot plays a
trajectory while the person reacts. The library (``library``; '' = the shipped example
``config/trajectories/sim_training.yaml``) is loaded and checked against the muscle set on
configure: a bad file fails the transition with one line (trajectory, muscle, sample).

- ``~/play`` (std_srvs/Trigger) plays the trajectory named by the ``trajectory_id``
  parameter (writable at run time); refused with the reason when the node is not active, a
  trajectory is playing or gliding, or the id is unknown.
- ``~/cancel`` (Trigger) glides to rest from wherever the reference is.
- ``pam/reference`` (sensor_msgs/JointState, Pa, RELIABLE_QOS: what the smoother publishes to
  the driver) at ``rate_hz`` while active: rest when idle, the trajectory (linear between its
  samples) while playing, then a glide to rest (at least ``glide_to_rest_s``). Every value
  goes through :class:`bip_ros.control.playback.Playback`'s ``PressureLimiter`` (the driver's
  rule): never outside [min, max], never faster than the rate limits. Do not run it beside
  the smoother: a second publisher on ``pam/reference`` latches the driver's e-stop (and the
  player, seeing it too, glides to rest and reports ``fault``).
- ``~/status`` (diagnostic_msgs/DiagnosticStatus, LATCHED_QOS) on every change and at 10 Hz
  while busy: ``message`` one of idle, playing, gliding, done, cancelled, fault; values
  ``trajectory_id``, ``progress`` (0..1), ``elapsed_s``, ``reason``. Plus ``/diagnostics``.

Deactivating while busy is a ``fault``: the publisher stops, so the driver's reference
timeout ramps it to safe. Lifecycle and start-up as bip_node (``autostart``,
``ros.runtime.run``).
"""
from __future__ import annotations

import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rclpy.lifecycle import Node as LifecycleNode
from rclpy.lifecycle import State, TransitionCallbackReturn
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from bip_ros import paths
from bip_ros.control.playback import Playback
from bip_ros.io.trajectory_library import LibraryError, TrajectoryLibrary, load_library
from bip_ros.params.nodes.trajectory_player import SPEC
from bip_ros.ros.commander import SingleCommander
from bip_ros.ros.convert import joint_state
from bip_ros.ros.declare import declare_params, muscle_set
from bip_ros.ros.diagnostics import Diagnostics, RateMeter
from bip_ros.ros.qos import LATCHED_QOS, RELIABLE_QOS
from bip_ros.ros.runtime import run
from bip_ros.ros.transitions import guard_transitions

#: status while busy and the single-commander check, this often (s)
STATUS_PERIOD_S = 0.1


class TrajectoryPlayer(LifecycleNode):
    def __init__(self, **kwargs) -> None:
        super().__init__('trajectory_player', **kwargs)
        self.p = p = declare_params(self, SPEC)
        self.muscles = muscle_set(p)
        guard_transitions(self)
        self.transition_error = ''
        self.library: TrajectoryLibrary | None = None
        self.playback: Playback | None = None
        self.lifecycle_state = 'unconfigured'
        self.pub_ref = None
        self.timer = None
        self.commander: SingleCommander | None = None
        self.published = 0
        self.plays = 0
        self.rate = RateMeter(50)
        self._last_tick: float | None = None
        self._last_status: tuple | None = None
        self._status_t = 0.0
        self._commander_t = 0.0
        self.pub_status = self.create_publisher(DiagnosticStatus, '~/status', LATCHED_QOS)
        self.create_service(Trigger, '~/play', self._srv_play)
        self.create_service(Trigger, '~/cancel', self._srv_cancel)
        self.diagnostics = Diagnostics(self, p['diagnostics_period_s'])
        self.diagnostics.add('player', self._diag)
        self._publish_status(force=True)

    # ------------------------------------------------------------------ lifecycle
    def library_path(self) -> Path:
        return Path(self.p['library']) if self.p['library'] else \
            paths.default_trajectory_library()

    def on_configure(self, state: State) -> TransitionCallbackReturn:
        path = self.library_path()
        try:
            lib = load_library(path, self.muscles)
            playback = Playback(self.muscles, self.p['glide_to_rest_s'],
                                self.p['max_rate_fraction'],
                                max_dt_s=max(0.05, 3.0 / self.p['rate_hz']))
        except (LibraryError, ValueError, OSError) as exc:
            self.transition_error = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            self.get_logger().error(f'configure refused: {self.transition_error}')
            self._publish_status(force=True, fault=self.transition_error)
            return TransitionCallbackReturn.FAILURE
        self.transition_error = ''
        self.library, self.playback = lib, playback
        self.pub_ref = self.create_lifecycle_publisher(JointState, 'pam/reference', RELIABLE_QOS)
        self.commander = SingleCommander(self, self.resolve_topic_name('pam/reference'))
        self.lifecycle_state = 'inactive'
        self.get_logger().info(f'library {path.name}: {len(lib)} trajectories '
                               f'({", ".join(lib.ids)}), {self.p["rate_hz"]:g} Hz')
        self._publish_status(force=True)
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: State) -> TransitionCallbackReturn:
        ret = super().on_activate(state)
        self.playback.limiter.reset()           # start at rest
        self._last_tick = None
        self.timer = self.create_timer(1.0 / self.p['rate_hz'], self._tick)
        self.lifecycle_state = 'active'
        self._publish_status(force=True)
        return ret

    def on_deactivate(self, state: State) -> TransitionCallbackReturn:
        self._stop_timer()
        if self.playback is not None and self.playback.busy:
            self.playback.fault('deactivated while playing')
            self.playback.state = 'fault'       # no more ticks: the driver ramps to safe
        self.lifecycle_state = 'inactive'
        self._publish_status(force=True)
        return super().on_deactivate(state)

    def on_cleanup(self, state: State) -> TransitionCallbackReturn:
        self._destroy_entities()
        self.lifecycle_state = 'unconfigured'
        self._publish_status(force=True)
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: State) -> TransitionCallbackReturn:
        self._destroy_entities()
        self.lifecycle_state = 'finalized'
        return TransitionCallbackReturn.SUCCESS

    def _stop_timer(self) -> None:
        if self.timer is not None:
            self.destroy_timer(self.timer)
            self.timer = None

    def _destroy_entities(self) -> None:
        self._stop_timer()
        if self.pub_ref is not None:
            self.destroy_lifecycle_publisher(self.pub_ref)
            self.pub_ref = None
        self.library = self.playback = self.commander = None

    def close(self) -> None:
        """Called by run() at exit."""
        self._destroy_entities()

    # ------------------------------------------------------------------ the tick
    def _tick(self) -> None:
        now = time.monotonic()
        dt = 1.0 / self.p['rate_hz'] if self._last_tick is None else now - self._last_tick
        self._last_tick = now
        pb = self.playback
        if now - self._commander_t >= STATUS_PERIOD_S and self.commander is not None:
            self._commander_t = now
            fault = self.commander.check()
            if fault and pb.state != 'fault' and pb.reason != fault:
                self.get_logger().error(f'{fault}: gliding to rest')
                pb.fault(fault)
        before = pb.state
        out = pb.step(dt)
        self.pub_ref.publish(joint_state(self.muscles.names, out,
                                         self.get_clock().now().to_msg()))
        self.published += 1
        self.rate.tick(now)
        if pb.state != before:
            self.get_logger().info(f'{pb.trajectory_id}: {before} -> {pb.state}'
                                   + (f' ({pb.reason})' if pb.reason else ''))
        self._publish_status(force=pb.state != before)

    # ------------------------------------------------------------------ services
    def _srv_play(self, req, resp):
        tid = str(self.p['trajectory_id'])
        pb = self.playback
        if self.lifecycle_state != 'active' or pb is None:
            resp.success, resp.message = False, f'trajectory_player is not active ' \
                                                f'({self.lifecycle_state})'
        elif pb.busy:
            resp.success, resp.message = False, f'busy: {pb.state} {pb.trajectory_id}'
        else:
            try:
                traj = self.library.get(tid)
            except LibraryError as exc:
                resp.success, resp.message = False, str(exc)
                return resp
            pb.play(traj)
            self.plays += 1
            self.get_logger().info(f'playing {tid} ({traj.duration_s:g} s)')
            self._publish_status(force=True)
            resp.success, resp.message = True, f'playing {tid} ({traj.duration_s:g} s)'
        return resp

    def _srv_cancel(self, req, resp):
        pb = self.playback
        if pb is None or not pb.cancel('cancel service'):
            resp.success = False
            resp.message = 'nothing to cancel' + ('' if pb is not None else
                                                  f' ({self.lifecycle_state})')
            return resp
        if self.lifecycle_state != 'active':
            pb.state = 'cancelled'
        self._publish_status(force=True)
        resp.success, resp.message = True, f'cancelled {pb.trajectory_id}: gliding to rest'
        return resp

    # ------------------------------------------------------------------ status
    def status_values(self) -> tuple[str, dict]:
        """(message, values) of the status topic."""
        pb = self.playback
        if pb is None:
            return 'fault' if self.transition_error else 'idle', {
                'trajectory_id': '', 'progress': 0.0, 'elapsed_s': 0.0,
                'reason': self.transition_error or self.lifecycle_state}
        return pb.state, {'trajectory_id': pb.trajectory_id, 'progress': pb.progress,
                          'elapsed_s': pb.elapsed_s, 'reason': pb.reason}

    def _publish_status(self, force: bool = False, fault: str = '') -> None:
        now = time.monotonic()
        busy = self.playback is not None and self.playback.busy
        if not force and not (busy and now - self._status_t >= STATUS_PERIOD_S):
            return
        self._status_t = now
        message, values = self.status_values()
        if fault:
            message, values['reason'] = 'fault', fault
        level = DiagnosticStatus.ERROR if message == 'fault' else DiagnosticStatus.OK
        msg = DiagnosticStatus(level=level, name=f'{self.get_name()}: status',
                               message=message, hardware_id=self.get_name())
        msg.values = [KeyValue(key='trajectory_id', value=values['trajectory_id']),
                      KeyValue(key='progress', value=f'{values["progress"]:.4f}'),
                      KeyValue(key='elapsed_s', value=f'{values["elapsed_s"]:.3f}'),
                      KeyValue(key='reason', value=str(values['reason']))]
        self.pub_status.publish(msg)

    def _diag(self):
        message, values = self.status_values()
        c = self.playback.limiter.counters if self.playback is not None else None
        values.update({'lifecycle': self.lifecycle_state, 'plays': self.plays,
                       'published': self.published, 'rate_hz': self.rate.rate(),
                       'library': str(self.library_path()),
                       'rate_hits': c.rate_hits if c else 0,
                       'clamp_hits': c.clamp_hits if c else 0})
        level = Diagnostics.ERROR if message == 'fault' else Diagnostics.OK
        return level, message, values


def main(args=None) -> int:
    return run(TrajectoryPlayer, args)


if __name__ == '__main__':
    raise SystemExit(main())
