"""``bip-ros collect``'s link to the running collection graph: recorder start/stop with the
demonstration's metadata (its ``participant``, ``trajectory_id``, ``repetition``, ``speed``
parameters), the ``trajectory_player`` (``trajectory_id`` parameter, ``~/play``, ``~/cancel``,
its latched ``trajectory_player/status``), the sim partner's restart where there is one, and
the driver's state from ``/diagnostics`` (``pam_driver: safety``: an e-stop or a fault aborts
the demonstration).

:class:`GraphLink` is an rclpy node in this process (the :class:`~bip_ros.graph.monitor.Monitor`
plus persistent clients); :func:`start_collection_graph` starts the simulated collection graph
(:mod:`bip_ros.graph.collection`'s node list) as processes.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from bip_ros.graph.errors import GraphError
from bip_ros.graph.monitor import Monitor
from bip_ros.graph.processes import Graph

__all__ = ['PLAYER', 'PlayerStatus', 'GraphLink', 'start_collection_graph',
           'stop_leftover_graph']

PLAYER = 'trajectory_player'
#: the driver's safety states that mean the demonstration cannot go on
DRIVER_ABORT_STATES = ('estop', 'ramp_to_safe', 'safe')


@dataclass
class PlayerStatus:
    """The player's last ``trajectory_player/status``: message (idle, playing, gliding, done,
    cancelled, fault), its values, and when it came (time.time())."""

    message: str = ''
    values: dict = field(default_factory=dict)
    rx: float = 0.0

    @property
    def progress(self) -> float:
        try:
            return float(self.values.get('progress', 'nan'))
        except ValueError:
            return float('nan')


class GraphLink(Monitor):
    """The collection graph seen from ``bip-ros collect`` (one rclpy node, own context)."""

    def __init__(self, domain_id: int, timeout_s: float = 20.0) -> None:
        super().__init__(domain_id)
        from diagnostic_msgs.msg import DiagnosticStatus
        from rcl_interfaces.srv import SetParameters
        from std_srvs.srv import Trigger

        from bip_ros.ros.qos import LATCHED_QOS
        self.timeout_s = float(timeout_s)
        self.player = PlayerStatus()
        self._trigger, self._set = Trigger, SetParameters
        n = self.node
        n.create_subscription(DiagnosticStatus, f'{PLAYER}/status', self._on_player, LATCHED_QOS)
        self._clients = {name: n.create_client(Trigger, name) for name in (
            '/recorder/start', '/recorder/stop', f'/{PLAYER}/play', f'/{PLAYER}/cancel',
            '/sim_partner/restart')}
        self._params = {node: n.create_client(SetParameters, f'/{node}/set_parameters')
                        for node in ('recorder', PLAYER)}

    def _on_player(self, m) -> None:
        with self.lock:
            self.player = PlayerStatus(m.message, {kv.key: kv.value for kv in m.values},
                                       time.time())

    # -- services
    def _wait(self, fut, what: str):
        deadline = time.monotonic() + self.timeout_s
        while not fut.done() and time.monotonic() < deadline:
            time.sleep(0.005)
        if not fut.done():
            raise GraphError(f'{what} timed out after {self.timeout_s:g} s')
        return fut.result()

    def trigger(self, service: str) -> tuple[bool, str]:
        """Call a Trigger service; ``(success, message)``. Raises GraphError when absent."""
        cli = self._clients[service]
        if not cli.wait_for_service(timeout_sec=self.timeout_s):
            raise GraphError(f'{service} not available (is the collection graph running?)')
        r = self._wait(cli.call_async(self._trigger.Request()), service)
        return bool(r.success), str(r.message)

    def has(self, service: str) -> bool:
        return self._clients[service].wait_for_service(timeout_sec=2.0)

    def set_params(self, node: str, values: dict[str, str]) -> None:
        """Set string parameters of ``node``. Raises GraphError when refused or absent."""
        from rclpy.parameter import Parameter
        cli = self._params[node]
        if not cli.wait_for_service(timeout_sec=self.timeout_s):
            raise GraphError(f'/{node}/set_parameters not available')
        req = self._set.Request()
        req.parameters = [Parameter(k, Parameter.Type.STRING, str(v)).to_parameter_msg()
                          for k, v in values.items()]
        r = self._wait(cli.call_async(req), f'/{node}/set_parameters')
        bad = [f'{k}: {res.reason}' for k, res in zip(values, r.results) if not res.successful]
        if bad or len(r.results) != len(values):
            raise GraphError(f'{node} refused ' + ('; '.join(bad) or 'the parameters'))

    # -- the demonstration's steps
    def prepare(self, participant: str, trajectory_id: str, repetition: int,
                speed: str = '') -> None:
        """The recorder's custom_data and the player's trajectory for the next demonstration;
        a sim partner (if any) gets a new reach from rest. The monitored streams start
        afresh (memory stays bounded over a long session)."""
        self.clear()
        self.set_params('recorder', {'participant': participant, 'trajectory_id': trajectory_id,
                                     'repetition': str(repetition), 'speed': speed})
        self.set_params(PLAYER, {'trajectory_id': trajectory_id})
        if self.has('/sim_partner/restart'):
            self.trigger('/sim_partner/restart')

    def start_recording(self) -> Path:
        ok, msg = self.trigger('/recorder/start')
        if not ok:
            raise GraphError(f'recorder refused to start: {msg}')
        return Path(msg)

    def stop_recording(self) -> str:
        ok, msg = self.trigger('/recorder/stop')
        return msg if ok else f'not stopped: {msg}'

    def play(self) -> float:
        """Start the player; the time (time.time()) of the call."""
        t = time.time()
        ok, msg = self.trigger(f'/{PLAYER}/play')
        if not ok:
            raise GraphError(f'{PLAYER} refused to play: {msg}')
        return t

    def cancel(self) -> str:
        """Cancel the player (it glides to rest); never raises."""
        try:
            return self.trigger(f'/{PLAYER}/cancel')[1]
        except GraphError as exc:
            return str(exc)

    def player_status(self) -> PlayerStatus:
        with self.lock:
            return self.player

    def driver_problem(self) -> str | None:
        """Why the driver cannot carry a demonstration now (e-stop, fault), or None."""
        with self.lock:
            safety = dict(self.diag.get('pam_driver: safety', {}))
        state = safety.get('state', '')
        if state in DRIVER_ABORT_STATES:
            faults = safety.get('faults', 'none')
            return f'driver {state}' + (f': {faults}' if faults not in ('', 'none') else '')
        return None

    def wait_ready(self, timeout_s: float) -> bool:
        """Driver state ok and the recorder and player services up."""
        ok = self.wait_for(lambda m: m.diag.get('pam_driver: safety', {}).get('state') == 'ok',
                           timeout_s)
        return ok and all(self._clients[s].wait_for_service(timeout_sec=timeout_s)
                          for s in ('/recorder/start', f'/{PLAYER}/play'))

    def close(self) -> None:
        for c in [*self._clients.values(), *self._params.values()]:
            try:
                self.node.destroy_client(c)
            except Exception:  # noqa: BLE001 - shutdown races
                pass
        super().close()


def _pgid_file(log_dir: Path) -> Path:
    return Path(log_dir) / 'graph.pgid'


def stop_leftover_graph(log_dir: Path, timeout_s: float = 10.0) -> int:
    """Stop the graph a killed ``bip-ros collect --sim`` left running (its process group, from
    ``log_dir/graph.pgid``, only the processes whose command line names ``log_dir``): SIGINT
    (the recorder closes its bag), then SIGKILL. Returns how many processes were stopped."""
    import os
    import signal as sig
    try:
        pgid = int(_pgid_file(log_dir).read_text().strip())
    except (OSError, ValueError):
        return 0
    mark = str(Path(log_dir).resolve())

    def members() -> list[int]:
        out = []
        for d in Path('/proc').iterdir():
            if not d.name.isdigit():
                continue
            try:
                if os.getpgid(int(d.name)) == pgid and \
                        mark in (d / 'cmdline').read_bytes().decode(errors='replace'):
                    out.append(int(d.name))
            except (OSError, ProcessLookupError):
                continue
        return out
    found = members()
    for signum in (sig.SIGINT, sig.SIGKILL):
        for pid in members():
            try:
                os.kill(pid, signum)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + timeout_s
        while members() and time.monotonic() < deadline:
            time.sleep(0.1)
        if not members():
            break
    _pgid_file(log_dir).unlink(missing_ok=True)
    return len(found)


def start_collection_graph(bags_dir: Path, library: Path, domain_id: int | None = None,
                           log_dir: Path | None = None, startup_timeout_s: float = 90.0
                           ) -> tuple[Graph, GraphLink]:
    """The simulated collection graph (:func:`bip_ros.graph.collection.collection_graph`:
    sim_plant, pam_driver, trajectory_player with ``library``, sim_partner following the
    robot, recorder writing into ``bags_dir``) and a :class:`GraphLink` to it, once the driver
    is up. Raises GraphError."""
    from bip_ros.graph.collection import CollectionOptions, collection_graph
    opts = CollectionOptions(library=str(library), out_dir=str(bags_dir), domain_id=domain_id,
                             log_dir=str(log_dir) if log_dir else None,
                             # every node then has a params file in log_dir on its command
                             # line, which stop_leftover_graph recognises
                             params={'sim_plant': {'initial_pressure': 'rest'}})
    g = collection_graph(opts)
    link = None
    try:
        _pgid_file(g.log_dir).write_text(str(g.pgid))
        link = GraphLink(g.domain_id)
        ready = link.wait_ready(startup_timeout_s)
        g.require_started(ready, 'driver/recorder/player not up', 'collection graph', GraphError)
    except BaseException:
        if link is not None:
            link.close()
        g.stop()
        raise
    return g, link
