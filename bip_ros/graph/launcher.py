"""``bip-ros handshake``: the whole node graph, headless, against the simulated plant.

Starts ``sim_plant``, ``pam_driver``, ``smoother``, ``bip_node`` and ``sim_partner`` (or
``replayer`` with ``--replay BAG``) as separate processes (``python -m bip_ros.ros.nodes.X``) with
the package's params files, on a private ``ROS_DOMAIN_ID`` (random unless given) with
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, all in one process group. A monitor node in this
process records the topics; after ``--duration`` s the graph is stopped (SIGINT, wait, then
SIGTERM/SIGKILL to stragglers), Fast DDS shared memory is cleaned, a summary is printed and
plots are written to ``--out``.

The same pieces (:class:`Graph`, :class:`Monitor`, :func:`summarize`) drive the integration
tests and ``bench/graph_latency.py``.
"""
from __future__ import annotations

import ctypes
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from bip_ros import paths

GRAPH_NODES = ('sim_plant', 'pam_driver', 'smoother', 'bip_node')
#: extra params files per node (before its own config/<node>.yaml)
EXTRA_PARAMS = {'sim_plant': ['plant'], 'pam_driver': [], 'sim_partner': ['sim_partner']}


# ---------------------------------------------------------------------- processes
def params_files(node: str) -> list[Path]:
    """``config/muscles.yaml`` + extras + ``config/<node>.yaml`` (those that exist)."""
    names = ['muscles', *EXTRA_PARAMS.get(node, []), node]
    out: list[Path] = []
    for n in names:
        p = paths.config_path(n)
        if p.is_file() and p not in out:
            out.append(p)
    return out


def node_command(node: str, params: dict | None = None,
                 overrides_file: Path | None = None) -> list[str]:
    """The command line of one node. ``params`` override the files' values.

    rcl gives a params file's ``<node>:`` entries precedence over ``-p`` (which counts as
    ``/**``), so overrides go into ``overrides_file`` (written here, passed last) when given,
    else as ``-p`` (enough for parameters the files do not set).
    """
    cmd = [sys.executable, '-m', f'bip_ros.ros.nodes.{node}', '--ros-args']
    for p in params_files(node):
        cmd += ['--params-file', str(p)]
    if params and overrides_file is not None:
        import yaml
        overrides_file.write_text(yaml.safe_dump({node: {'ros__parameters': dict(params)}}))
        cmd += ['--params-file', str(overrides_file)]
    else:
        for k, v in (params or {}).items():
            cmd += ['-p', f'{k}:={_ros_value(v)}']
    return cmd


def _ros_value(v) -> str:
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return '[' + ','.join(_ros_value(x) for x in v) + ']'
    return str(v)


def _child_setup() -> None:  # pragma: no cover - runs in the child
    """Children die with the launcher (Linux PR_SET_PDEATHSIG), so none is left orphaned."""
    try:
        libc = ctypes.CDLL('libc.so.6', use_errno=True)
        libc.prctl(1, signal.SIGTERM, 0, 0, 0)   # PR_SET_PDEATHSIG
    except OSError:
        pass


@dataclass
class Child:
    name: str
    cmd: list[str]
    proc: subprocess.Popen
    log: Path


class Graph:
    """The node processes of one run, in one process group, on a private domain."""

    def __init__(self, domain_id: int | None = None, log_dir: Path | None = None) -> None:
        self.domain_id = int(domain_id) if domain_id is not None else random.randint(10, 200)
        self.log_dir = Path(log_dir) if log_dir else Path(os.environ.get('TMPDIR', '/tmp')) / \
            f'bip_ros_graph_{os.getpid()}_{self.domain_id}'
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.children: dict[str, Child] = {}
        self.pgid: int | None = None
        self.env = dict(os.environ, ROS_DOMAIN_ID=str(self.domain_id),
                        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
        self.env.pop('ROS_LOCALHOST_ONLY', None)

    def start(self, node: str, params: dict | None = None, name: str | None = None) -> Child:
        name = name or node
        cmd = node_command(node, params, self.log_dir / f'{name}.params.yaml')
        log = self.log_dir / f'{name}.log'
        fh = open(log, 'ab')
        kw = dict(process_group=self.pgid if self.pgid is not None else 0)
        proc = subprocess.Popen(cmd, env=self.env, stdout=fh, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, **kw)
        fh.close()
        if self.pgid is None:
            self.pgid = proc.pid
        child = Child(name, cmd, proc, log)
        self.children[name] = child
        return child

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        child = self.children[name]
        if child.proc.poll() is None:
            child.proc.send_signal(sig)
        child.proc.wait(timeout=10)

    def alive(self) -> dict[str, bool]:
        return {n: c.proc.poll() is None for n, c in self.children.items()}

    def stop(self, timeout_s: float = 8.0) -> dict[str, int | None]:
        """SIGINT every child, wait, then SIGTERM and SIGKILL stragglers; clean shared memory.

        Returns the exit codes by name (negative: killed by that signal)."""
        for c in self.children.values():
            if c.proc.poll() is None:
                try:
                    c.proc.send_signal(signal.SIGINT)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + timeout_s
        for sig, wait in ((None, timeout_s), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
            if sig is not None:
                for c in self.children.values():
                    if c.proc.poll() is None:
                        c.proc.send_signal(sig)
                deadline = time.monotonic() + wait
            for c in self.children.values():
                try:
                    c.proc.wait(timeout=max(deadline - time.monotonic(), 0.01))
                except subprocess.TimeoutExpired:
                    pass
            if all(c.proc.poll() is not None for c in self.children.values()):
                break
        if self.pgid is not None:   # anything else left in the group (grandchildren)
            try:
                os.killpg(self.pgid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        clean_shm()
        return {n: c.proc.returncode for n, c in self.children.items()}

    def group_members(self) -> list[int]:
        """Live processes still in the graph's process group."""
        if self.pgid is None:
            return []
        out = []
        for d in Path('/proc').iterdir():
            if not d.name.isdigit():
                continue
            try:
                if os.getpgid(int(d.name)) == self.pgid:
                    stat = (d / 'stat').read_text()
                    if stat.rsplit(')', 1)[1].split()[0] != 'Z':
                        out.append(int(d.name))
            except (ProcessLookupError, PermissionError, OSError):
                continue
        return out


def clean_shm() -> int:
    """``fastdds shm clean`` if on PATH, else remove Fast DDS files in /dev/shm that no live
    process has open or mapped (left by killed nodes). Returns the number of files removed."""
    tool = shutil.which('fastdds')
    if tool:
        subprocess.run([tool, 'shm', 'clean'], capture_output=True, timeout=30, check=False)
        return -1
    shm = Path('/dev/shm')
    cands = [p for p in shm.glob('*fastrtps_*')] if shm.is_dir() else []
    if not cands:
        return 0
    used: set[str] = set()
    for d in Path('/proc').iterdir():
        if not d.name.isdigit():
            continue
        try:
            for line in (d / 'maps').read_text().splitlines():
                if '/dev/shm/' in line:
                    used.add(line.split(None, 5)[-1].replace(' (deleted)', ''))
            for fd in (d / 'fd').iterdir():
                target = os.readlink(fd)
                if target.startswith('/dev/shm/'):
                    used.add(target)
        except (OSError, PermissionError):
            continue
    removed = 0
    for p in cands:
        if str(p) not in used:
            try:
                p.unlink()
                removed += 1
            except OSError:
                pass
    return removed


# ---------------------------------------------------------------------- monitor
@dataclass
class Series:
    rx: list = field(default_factory=list)       # receive time (time.time())
    t: list = field(default_factory=list)        # header stamp (s)
    v: list = field(default_factory=list)


class Monitor:
    """An rclpy node in this process (own context, own domain) recording the graph."""

    def __init__(self, domain_id: int) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PointStamped
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Bool, Float64MultiArray
        from trajectory_msgs.msg import JointTrajectory

        from bip_ros.ros.qos import COMMAND_QOS, LATCHED_QOS, RELIABLE_QOS, SENSOR_QOS
        self._rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context, domain_id=int(domain_id),
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.node = rclpy.create_node('handshake_monitor', context=self.context)
        self.lock = threading.RLock()
        self.hand, self.phase, self.traj = Series(), Series(), Series()
        self.reference, self.state, self.active = Series(), Series(), Series()
        self.hand_rx: dict[tuple[int, int], float] = {}
        self.latency: list[float] = []
        self.diag: dict[str, dict[str, str]] = {}
        self.names: list[str] | None = None
        n = self.node
        n.create_subscription(PointStamped, '/human/right_hand', self._on_hand, SENSOR_QOS)
        n.create_subscription(Float64MultiArray, '/bip/phase', self._on_phase, RELIABLE_QOS)
        n.create_subscription(JointTrajectory, '/bip/trajectory', self._on_traj, COMMAND_QOS)
        n.create_subscription(JointState, '/pam/reference', self._on_ref, RELIABLE_QOS)
        n.create_subscription(JointState, '/pam/state', self._on_state, SENSOR_QOS)
        n.create_subscription(Bool, '/bip/active', self._on_active, LATCHED_QOS)
        n.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, RELIABLE_QOS)
        try:                        # the same low-overhead executor as the nodes (common.run)
            from rclpy.experimental import EventsExecutor
            self.executor = EventsExecutor(context=self.context)
        except ImportError:
            self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(n)
        self._stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while not self._stop and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - shutdown races
                if self._stop:
                    break

    @staticmethod
    def _stamp(h) -> float:
        return h.stamp.sec + h.stamp.nanosec * 1e-9

    def _on_hand(self, m) -> None:
        now = time.time()
        with self.lock:
            self.hand.rx.append(now)
            self.hand.t.append(self._stamp(m.header))
            self.hand.v.append((m.point.x, m.point.y, m.point.z))
            self.hand_rx[(m.header.stamp.sec, m.header.stamp.nanosec)] = now

    def _on_phase(self, m) -> None:
        with self.lock:
            self.phase.rx.append(time.time())
            self.phase.v.append(tuple(m.data))

    def _on_traj(self, m) -> None:
        now = time.time()
        times = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9
                          for p in m.points])
        pos = np.array([p.positions for p in m.points]) if m.points else np.zeros((0, 0))
        with self.lock:
            self.names = self.names or list(m.joint_names)
            self.traj.rx.append(now)
            self.traj.t.append(self._stamp(m.header))
            self.traj.v.append((times, pos))
            rx = self.hand_rx.get((m.header.stamp.sec, m.header.stamp.nanosec))
            if rx is not None:
                self.latency.append(now - rx)

    def _append_joint_state(self, series: 'Series', m) -> None:
        with self.lock:
            self.names = self.names or list(m.name)
            series.rx.append(time.time())
            series.t.append(self._stamp(m.header))
            series.v.append(np.asarray(m.position))

    def _on_ref(self, m) -> None:
        self._append_joint_state(self.reference, m)

    def _on_state(self, m) -> None:
        self._append_joint_state(self.state, m)

    def _on_active(self, m) -> None:
        with self.lock:
            self.active.rx.append(time.time())
            self.active.v.append(bool(m.data))

    def _on_diag(self, m) -> None:
        with self.lock:
            for st in m.status:
                self.diag[st.name] = {kv.key: kv.value for kv in st.values}

    # -- helpers
    def wait_for(self, cond, timeout_s: float, poll_s: float = 0.05) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                if cond(self):
                    return True
            time.sleep(poll_s)
        return False

    def call(self, service: str, timeout_s: float = 10.0) -> tuple[bool, str]:
        """Call a std_srvs/Trigger service; (success, message), (False, reason) on timeout."""
        from std_srvs.srv import Trigger
        cli = self.node.create_client(Trigger, service)
        try:
            if not cli.wait_for_service(timeout_sec=timeout_s):
                return False, f'{service} not available'
            fut = cli.call_async(Trigger.Request())
            deadline = time.monotonic() + timeout_s
            while not fut.done() and time.monotonic() < deadline:
                time.sleep(0.01)
            if not fut.done():
                return False, f'{service} timed out'
            r = fut.result()
            return bool(r.success), r.message
        finally:
            self.node.destroy_client(cli)

    def clear(self) -> None:
        with self.lock:
            for s in (self.hand, self.phase, self.traj, self.reference, self.state, self.active):
                s.rx.clear(), s.t.clear(), s.v.clear()
            self.hand_rx.clear()
            self.latency.clear()

    def close(self) -> None:
        self._stop = True
        self.thread.join(timeout=2.0)
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            self._rclpy.try_shutdown(context=self.context)


# ---------------------------------------------------------------------- analysis
def _rate(rx: list, t0: float, t1: float) -> float:
    rx = np.asarray(rx)
    rx = rx[(rx >= t0) & (rx <= t1)]
    return float((len(rx) - 1) / (rx[-1] - rx[0])) if len(rx) > 2 and rx[-1] > rx[0] else 0.0


def predicted_at(mon: Monitor, t: np.ndarray) -> np.ndarray:
    """The latest trajectory received before each ``t`` (header-stamp clock), evaluated at
    ``t`` by linear interpolation; NaN before the first trajectory."""
    out = np.full((len(t), len(mon.names or [])), np.nan)
    if not mon.traj.t or not mon.names:
        return out
    rx = np.asarray(mon.traj.rx)
    # receive times and stamps share the wall clock here (sim time is not used in the graph)
    idx = np.searchsorted(rx, t, side='right') - 1
    for i, k in enumerate(idx):
        if k < 0:
            continue
        times, pos = mon.traj.v[k]
        if len(times) == 0:
            continue
        tau = t[i] - mon.traj.t[k]
        for j in range(pos.shape[1]):
            out[i, j] = np.interp(tau, times, pos[:, j])
    return out


def active_spans(mon: Monitor, t_end: float) -> list[tuple[float, float]]:
    spans, start = [], None
    for rx, v in zip(mon.active.rx, mon.active.v):
        if v and start is None:
            start = rx
        elif not v and start is not None:
            spans.append((start, rx))
            start = None
    if start is not None:
        spans.append((start, t_end))
    return spans


def summarize(mon: Monitor, t0: float, t1: float) -> dict:
    """Rates, final phase, tracking errors and latency over the receive window [t0, t1]."""
    with mon.lock:
        s: dict = {'window_s': t1 - t0}
        s['rate_hand_hz'] = _rate(mon.hand.rx, t0, t1)
        s['rate_trajectory_hz'] = _rate(mon.traj.rx, t0, t1)
        s['rate_reference_hz'] = _rate(mon.reference.rx, t0, t1)
        s['rate_state_hz'] = _rate(mon.state.rx, t0, t1)
        s['n_trajectories'] = len(mon.traj.rx)
        drv = mon.diag.get('pam_driver: control loop', {})
        for k in ('rate_hz', 'period_p50_ms', 'period_p99_ms'):
            if k in drv:
                s[f'driver_{k}'] = float(drv[k])
        ph = np.asarray(mon.phase.v) if mon.phase.v else np.zeros((0, 4))
        s['final_phase'] = float(ph[-1, 0]) if len(ph) else float('nan')
        s['max_phase'] = float(ph[:, 0].max()) if len(ph) else float('nan')
        s['interactions'] = sum(1 for v in mon.active.v if v)
        lat = np.asarray(mon.latency) * 1e3
        if lat.size:
            s['latency_ms_p50'] = float(np.percentile(lat, 50))
            s['latency_ms_p99'] = float(np.percentile(lat, 99))
            s['latency_ms_max'] = float(lat.max())
        if mon.state.t and mon.reference.t:
            st_t, st = np.asarray(mon.state.t), np.vstack(mon.state.v)
            rf_t, rf = np.asarray(mon.reference.t), np.vstack(mon.reference.v)
            k = np.searchsorted(rf_t, st_t, side='right') - 1
            ok = k >= 0
            err = st[ok] - rf[k[ok]]
            s['tracking_rmse_pa'] = float(np.sqrt(np.mean(err ** 2))) if err.size else 0.0
            s['tracking_max_pa'] = float(np.abs(err).max()) if err.size else 0.0
            pred = predicted_at(mon, st_t)
            good = np.all(np.isfinite(pred), axis=1)
            spans = active_spans(mon, t1)
            in_active = np.zeros(len(st_t), bool)
            for a, b in spans:
                in_active |= (st_t >= a + 1.0) & (st_t <= b)   # 1 s for the smoother to engage
            sel = good & in_active
            if sel.any():
                e = st[sel] - pred[sel]
                span = np.ptp(pred[sel], axis=0)
                s['prediction_rmse_pa'] = float(np.sqrt(np.mean(e ** 2)))
                s['prediction_span_pa'] = float(span.max())
                s['prediction_samples'] = int(sel.sum())
    return s


def plot(mon: Monitor, out: Path) -> list[Path]:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    out.mkdir(parents=True, exist_ok=True)
    files = []
    with mon.lock:
        t0 = min([x[0] for x in (mon.hand.rx, mon.state.rx) if x] or [0.0])
        if mon.hand.v:
            h = np.asarray(mon.hand.v)
            fig, ax = plt.subplots(figsize=(8, 4))
            for j, lab in enumerate('xyz'):
                ax.plot(np.asarray(mon.hand.t) - t0, h[:, j], label=lab)
            ax.set(xlabel='t (s)', ylabel='hand position (m)', title='/human/right_hand')
            ax.legend()
            files.append(out / 'hand.png')
            fig.savefig(files[-1], dpi=90)
            plt.close(fig)
        if mon.phase.v:
            p = np.asarray(mon.phase.v)
            fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
            tt = np.asarray(mon.phase.rx) - t0
            a1.plot(tt, p[:, 0])
            a1.fill_between(tt, p[:, 0] - p[:, 2], p[:, 0] + p[:, 2], alpha=0.3)
            a1.set(ylabel='phase')
            a2.plot(tt, p[:, 1])
            a2.set(xlabel='t (s)', ylabel='phase velocity (1/s)')
            for a, b in active_spans(mon, tt[-1] + t0):
                a1.axvspan(a - t0, b - t0, color='g', alpha=0.08)
            files.append(out / 'phase.png')
            fig.savefig(files[-1], dpi=90)
            plt.close(fig)
        if mon.state.v and mon.names:
            st_t, st = np.asarray(mon.state.t), np.vstack(mon.state.v)
            pred = predicted_at(mon, st_t)
            rf_t = np.asarray(mon.reference.t)
            rf = np.vstack(mon.reference.v) if mon.reference.v else None
            span = np.nan_to_num(np.nanmax(pred, 0) - np.nanmin(pred, 0)) if \
                np.isfinite(pred).any() else np.ptp(st, 0)
            pick = np.argsort(span)[::-1][:4]
            fig, axes = plt.subplots(len(pick), 1, figsize=(8, 2.2 * len(pick)), sharex=True)
            for ax, j in zip(np.atleast_1d(axes), pick):
                ax.plot(st_t - t0, st[:, j] / 1e3, label='measured')
                ax.plot(st_t - t0, pred[:, j] / 1e3, label='predicted (/bip/trajectory)')
                if rf is not None:
                    ax.step(rf_t - t0, rf[:, j] / 1e3, where='post', label='reference')
                ax.set(ylabel='kPa', title=mon.names[j])
            np.atleast_1d(axes)[0].legend(fontsize=7)
            np.atleast_1d(axes)[-1].set(xlabel='t (s)')
            fig.tight_layout()
            files.append(out / 'pressures.png')
            fig.savefig(files[-1], dpi=90)
            plt.close(fig)
    return files


# ---------------------------------------------------------------------- one run
@dataclass
class RunOptions:
    duration_s: float = 15.0
    replay: str | None = None
    replay_rate: float = 1.0
    domain_id: int | None = None
    model: str | None = None
    speed: str = 'normal'
    participant: int = 0
    seed: int = 0
    publish_rate_hz: float = 3.0
    per_observation: bool = False
    startup_timeout_s: float = 60.0
    bip_params: dict = field(default_factory=dict)
    partner_params: dict = field(default_factory=dict)
    log_dir: str | None = None
    backend: str = 'sim'        # sim: sim_plant node over DDS; internal: plant inside the driver


def start_graph(opts: RunOptions) -> tuple[Graph, Monitor]:
    """Start the graph and the monitor, wait until it is up (driver state and bip_node seen),
    then start the partner's reach / the replay. Raises RuntimeError on a failed start."""
    g = Graph(opts.domain_id, Path(opts.log_dir) if opts.log_dir else None)
    mon = Monitor(g.domain_id)
    try:
        if opts.backend == 'sim':
            g.start('sim_plant')
        elif opts.backend != 'internal':
            raise ValueError(f"backend must be 'sim' or 'internal', got {opts.backend!r}")
        # the lifecycle nodes bring themselves to active (autostart; pam_driver's configure
        # waits for sim_plant's first /pam/sensor)
        g.start('pam_driver', {'backend': opts.backend, 'autostart': True})
        g.start('smoother')
        bip = {'autostart': True, 'publish_rate_hz': float(opts.publish_rate_hz),
               'publish_on_observation': bool(opts.per_observation), **opts.bip_params}
        if opts.model:
            bip['model_path'] = str(Path(opts.model).resolve())
        g.start('bip_node', bip)
        if opts.replay:
            g.start('replayer', {'bag': str(Path(opts.replay).resolve()),
                                 'rate': float(opts.replay_rate), 'autoplay': False,
                                 'start_delay_s': 0.5})
        else:
            g.start('sim_partner', {'speed': opts.speed, 'participant_index': opts.participant,
                                    'seed': opts.seed, 'wait_for_restart': True,
                                    'start_delay_s': 1.0, **opts.partner_params})
        # Up = every stream seen and the driver's supervisor out of its start-up ramp (state
        # 'ok' in its /diagnostics): until then the driver may still be settling.
        ok = mon.wait_for(lambda m: m.state.rx and m.active.rx and
                          (m.hand.rx or opts.replay) and m.reference.rx and
                          m.diag.get('pam_driver: safety', {}).get('state') == 'ok',
                          opts.startup_timeout_s)
        dead = [n for n, a in g.alive().items() if not a]
        if dead or not ok:
            why = f'exited: {", ".join(dead)}' if dead else 'no driver state/bip_node seen'
            raise RuntimeError(f'graph did not start ({why}); logs in {g.log_dir}')
        srv = '/replayer/start' if opts.replay else '/sim_partner/restart'
        good, msg = mon.call(srv)
        if not good:
            raise RuntimeError(f'{srv}: {msg}')
    except BaseException:
        mon.close()
        g.stop()
        raise
    return g, mon


def _print_summary(s: dict, exits: dict, out: Path, files: list[Path]) -> None:
    def f(k, fmt='{:.1f}', unit=''):
        return (fmt.format(s[k]) + unit) if k in s else 'n/a'
    print(f'rates: hand {f("rate_hand_hz")} Hz, trajectory {f("rate_trajectory_hz")} Hz, '
          f'reference {f("rate_reference_hz")} Hz, state {f("rate_state_hz")} Hz, driver loop '
          f'{f("driver_rate_hz")} Hz (period p50 {f("driver_period_p50_ms", "{:.2f}")} ms, '
          f'p99 {f("driver_period_p99_ms", "{:.2f}")} ms)')
    print(f'phase: final {f("final_phase", "{:.3f}")}, max {f("max_phase", "{:.3f}")}; '
          f'interactions started {s.get("interactions", 0)}')
    print(f'pressure tracking: measured vs reference RMSE {f("tracking_rmse_pa", "{:.0f}")} Pa '
          f'(max {f("tracking_max_pa", "{:.0f}")} Pa); measured vs predicted trajectory RMSE '
          f'{f("prediction_rmse_pa", "{:.0f}")} Pa over a span of '
          f'{f("prediction_span_pa", "{:.0f}")} Pa')
    print(f'hand -> trajectory latency: p50 {f("latency_ms_p50", "{:.2f}")} ms, '
          f'p99 {f("latency_ms_p99", "{:.2f}")} ms')
    bad = {n: c for n, c in exits.items() if c not in (0, None)}
    print(f'shutdown: {"clean" if not bad else "exit codes " + json.dumps(bad)}; '
          f'plots: {", ".join(str(p) for p in files) or "none"}; summary: {out / "summary.json"}')


def cmd_handshake(args) -> int:
    from bip_ros.cli import CliError
    if not (0 < args.duration <= 3600):
        raise CliError(f'--duration must lie in (0, 3600] s, got {args.duration}')
    if args.replay and not Path(args.replay).is_dir():
        raise CliError(f'{args.replay}: no such bag directory')
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        raise CliError(f'--domain-id must lie in 0..232, got {args.domain_id}')
    out = Path(args.out)
    opts = RunOptions(duration_s=args.duration, replay=args.replay, domain_id=args.domain_id,
                      model=args.model, speed=args.speed, publish_rate_hz=args.publish_rate,
                      per_observation=args.per_observation, replay_rate=1.0,
                      log_dir=str(out / 'logs'), backend=args.backend)
    out.mkdir(parents=True, exist_ok=True)
    print(f'starting the graph on ROS_DOMAIN_ID={opts.domain_id or "(random)"} '
          f'(logs in {out / "logs"}) ...', flush=True)
    interrupted = False
    try:
        g, mon = start_graph(opts)
    except RuntimeError as exc:
        raise CliError(str(exc)) from None
    t0 = time.time()
    print(f'running {args.duration:g} s on domain {g.domain_id}, driven by '
          f'{"replay of " + args.replay if args.replay else "sim_partner (" + args.speed + ")"}'
          ' ...', flush=True)
    try:
        while time.time() - t0 < args.duration:
            time.sleep(0.1)
            dead = [n for n, a in g.alive().items() if not a]
            if dead:
                print(f'bip-ros: warning: {", ".join(dead)} exited early (see logs)',
                      file=sys.stderr)
                break
    except KeyboardInterrupt:
        interrupted = True
        print('interrupted; shutting down', file=sys.stderr)
    t1 = time.time()
    exits: dict = {}
    try:
        summary = summarize(mon, t0, t1)
    finally:
        mon.close()
        exits = g.stop()
    summary['exit_codes'] = exits
    summary['domain_id'] = g.domain_id
    summary['orphans'] = g.group_members()
    files = plot_from_summary_monitor(mon, out)
    (out / 'summary.json').write_text(json.dumps(summary, indent=2))
    _print_summary(summary, exits, out, files)
    return 130 if interrupted else 0


def plot_from_summary_monitor(mon: Monitor, out: Path) -> list[Path]:
    try:
        return plot(mon, out)
    except Exception as exc:  # noqa: BLE001 - plots must not hide the summary
        print(f'bip-ros: warning: plotting failed: {exc}', file=sys.stderr)
        return []


def add_parser(sub) -> None:
    p = sub.add_parser('handshake', help='run the whole node graph headless and report',
                       description=__doc__.splitlines()[0])
    p.add_argument('--duration', type=float, default=15.0, help='seconds to run (default 15)')
    p.add_argument('--replay', metavar='BAG', help='drive the graph with a bag\'s hand stream '
                   'instead of sim_partner')
    p.add_argument('--out', default='out/handshake', help='folder for plots and summary.json')
    p.add_argument('--domain-id', type=int, default=None, help='ROS_DOMAIN_ID (default random)')
    p.add_argument('--model', default=None, help='BIP model (default: the bundled one)')
    p.add_argument('--speed', default='normal', choices=('fast', 'normal', 'slow', 'none'),
                   help='sim_partner speed')
    p.add_argument('--publish-rate', type=float, default=3.0, help='/bip/trajectory Hz')
    p.add_argument('--per-observation', action='store_true',
                   help='publish /bip/trajectory after every hand observation')
    p.add_argument('--backend', choices=('sim', 'internal'), default='sim',
                   help='sim: the sim_plant node over DDS (default); internal: the plant '
                        'inside pam_driver (one process and two 500 Hz streams fewer)')
    p.set_defaults(func=cmd_handshake)
