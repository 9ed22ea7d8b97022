"""The one entry-point shape of every node (:func:`run`), the start-up of lifecycle nodes
(:func:`bring_up`) and the executor they spin on."""
from __future__ import annotations

import gc
import os
import signal
import sys
import threading
from pathlib import Path
from typing import Callable, Iterable

import rclpy
import rclpy.executors
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


class StartupError(Exception):
    """A node cannot start (bad parameter, missing file); main() logs one line and exits 2."""


class TransitionFailed(StartupError):
    """A lifecycle transition driven by :func:`bring_up` failed. ``logged``: the node has
    logged why already (its ``transition_error``), so :func:`run` prints nothing more."""

    def __init__(self, message: str, logged: bool = False) -> None:
        super().__init__(message)
        self.logged = logged


def require(cond: bool, message: str) -> None:
    """Raise :class:`StartupError` with ``message`` unless ``cond``."""
    if not cond:
        raise StartupError(message)


def make_executor():
    """rclpy's C++ EventsExecutor where this rclpy has it (Jazzy backport, several times less
    overhead per message than the Python executor: matters for the 500 Hz nodes on a small
    PC), else the SingleThreadedExecutor. ``BIP_ROS_EXECUTOR=single`` forces the latter."""
    if os.environ.get('BIP_ROS_EXECUTOR', '') != 'single':
        try:
            from rclpy.experimental import EventsExecutor
            return EventsExecutor()
        except ImportError:
            pass
    return rclpy.executors.SingleThreadedExecutor()


def bring_up(node: Node) -> bool:
    """Configure and activate a lifecycle node whose ``autostart`` parameter is true (what
    ``run`` does after construction, and in-process tests through this same function).

    Returns whether it did (False: not a lifecycle node, or ``autostart`` false: a lifecycle
    manager drives it). Raises :class:`TransitionFailed` when a transition does not succeed;
    the message is the node's ``transition_error`` when it set one.
    """
    from rclpy.lifecycle import Node as LifecycleNode
    from rclpy.lifecycle import TransitionCallbackReturn

    if not isinstance(node, LifecycleNode):
        return False
    if not (node.has_parameter('autostart') and node.get_parameter('autostart').value):
        return False
    for transition in ('configure', 'activate'):
        ret = getattr(node, f'trigger_{transition}')()
        if ret != TransitionCallbackReturn.SUCCESS:
            why = str(getattr(node, 'transition_error', '') or '')
            raise TransitionFailed(why or f'{node.get_name()}: {transition} failed',
                                   logged=bool(why))
    return True


def params_files(args: Iterable[str]) -> list[str]:
    """The ``--params-file`` arguments of a node's command line (in every ``--ros-args``
    section), in order."""
    files, in_ros, want = [], False, False
    for arg in args:
        if want:
            files.append(arg)
            want = False
        elif arg == '--ros-args':
            in_ros = True
        elif arg == '--':
            in_ros = False
        elif in_ros and arg == '--params-file':
            want = True
    return files


def check_params_files(args: Iterable[str]) -> str | None:
    """None when every ``--params-file`` in ``args`` passes
    :func:`bip_ros.params.files.check_file` (undeclared keys, unknown node names, wrong
    types, values out of range), else the one line saying what is wrong. A file that cannot
    be read or parsed is left to rcl, which says so itself."""
    from bip_ros.params import ConfigError
    from bip_ros.params.files import check_file
    from bip_ros.params.loader import read_param_file

    for path in params_files(args):
        try:
            read_param_file(path)
        except ConfigError:
            continue
        try:
            check_file(path)
        except ConfigError as exc:
            return str(exc).splitlines()[0]
    return None


def _preflight(args: list[str]) -> str | None:
    """What must stop a node before rcl starts: a bad params file, or security requested
    (and enforced) on a middleware without the security plugins. Prints a warning when
    security is requested but not enforced and cannot be provided."""
    from bip_ros.ros.security import enforced, security_problem

    line = check_params_files(args)
    if line:
        return line
    problem = security_problem()
    if problem and enforced(os.environ):
        return problem
    if problem:
        print(f'[WARN] {problem}', file=sys.stderr)
    return None



def _logger_name(make_node: Callable[[], Node]) -> str:
    """The name to log under before a node exists: the node module's name (``bip_node`` for
    ``bip_ros.ros.nodes.bip_node.BipNode``), else rclpy's default."""
    module = getattr(make_node, '__module__', '') or ''
    if module == '__main__':        # python -m bip_ros.ros.nodes.<node>
        spec = getattr(sys.modules.get('__main__'), '__spec__', None)
        module = getattr(spec, 'name', '') or ''
    if module.startswith('bip_ros.ros.nodes.'):
        return module.rsplit('.', 1)[-1]
    return Path(sys.argv[0]).stem if sys.argv and sys.argv[0] else 'bip_ros'


def _log_error(node: Node | None, name: str, message: str) -> None:
    """One error line through rcutils: the node's logger (also on ``/rosout``) when the node
    exists, else the logger of ``name``."""
    import rclpy.logging

    try:
        logger = node.get_logger() if node is not None else rclpy.logging.get_logger(name)
        logger.error(message)
    except Exception:  # noqa: BLE001 - logging must not hide the error itself
        print(f'[ERROR] [{name}]: {message}', file=sys.stderr)


def _ignore_signals() -> dict:
    """SIGINT and SIGTERM ignored from here on; returns the previous handlers (empty when not
    on the main thread, where Python allows no handler: tests)."""
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            previous[sig] = signal.signal(sig, signal.SIG_IGN)
        except ValueError:
            pass
    return previous


def run(make_node: Callable[[], Node], args: Iterable[str] | None = None, *,
        restore_signals: bool = False) -> int:
    """The one entry-point shape: init, build, spin, clean shutdown; exit codes 0 / 2.
    When the node runs as its own process (``main()`` called by the console script, the
    ``ros2 run`` wrapper or ``python -m``, with no argument list), the process ends right
    after the clean shutdown (:mod:`bip_ros.ros.fast_exit`: streams flushed, ``atexit``
    handlers run, ``os._exit`` with the same code), without interpreter finalization;
    ``BIP_ROS_FAST_EXIT=0`` turns this off. Called from a test function it returns.
    """
    from bip_ros.ros.fast_exit import maybe_exit

    code = _run(make_node, args, restore_signals)
    return maybe_exit(code, sys._getframe(1), args is not None)


def _run(make_node: Callable[[], Node], args: Iterable[str] | None,
         restore_signals: bool) -> int:
    """:func:`run` without the fast exit.

    rclpy's own signal handler would invalidate the context on SIGINT before ``close()``
    runs; here SIGINT and SIGTERM only set a flag that ends the spin loop, so
    ``close()`` runs with a live context (the driver ramps to safe and vents there), then
    the node and the executor are destroyed and rclpy shut down. From the first signal on,
    further SIGINT / SIGTERM are ignored (a double Ctrl-C, or ``ros2 launch`` forwarding a
    second SIGINT after the process group's, must not abort the close: a KeyboardInterrupt
    inside a pybind11 call terminates the process). They stay ignored when ``run`` returns
    (the process is ending); ``restore_signals`` puts the previous handlers back (a caller
    that goes on). A lifecycle node with ``autostart`` is brought to active
    (:func:`bring_up`) before spinning. A command line that rcl refuses (an unparseable
    ``--params-file``), a :class:`StartupError` and a failed start-up transition give one
    line through rcutils (the node's logger, or the node module's name before the node
    exists) and exit 2, as do a params file that ``check_file`` refuses (every
    ``--params-file``, not only the first) and ``ROS_SECURITY_ENABLE=true`` with
    ``ROS_SECURITY_STRATEGY=Enforce`` on a Fast DDS without security plugins.
    """
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.signals import SignalHandlerOptions

    name = _logger_name(make_node)
    args = list(sys.argv if args is None else args)
    line = _preflight(args)
    if line:
        _log_error(None, name, line)
        return 2
    stop = threading.Event()

    def _interrupt(signum, frame):
        # Only set a flag: an exception raised from a signal handler can land inside a
        # pybind11 call (e.g. while rclpy takes a message) and come out as a RuntimeError.
        stop.set()

    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            previous[sig] = signal.signal(sig, _interrupt)
        except ValueError:          # not the main thread (tests): keep the defaults
            pass
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:
        line = str(exc).splitlines()[0] if str(exc) else 'rcl initialisation failed'
        _log_error(None, name, line)
        _restore(previous, restore_signals)
        return 2
    node = executor = None
    code = 0
    try:
        node = make_node()
        if not stop.is_set():       # a signal during construction: no start-up transitions
            bring_up(node)
        executor = make_executor()
        executor.add_node(node)
        # Wake at least every 0.2 s to see the stop flag (rclpy's own signal handler, which
        # would wake the wait set, is off so that close() still has a live context).
        while rclpy.ok() and not stop.is_set():
            executor.spin_once(timeout_sec=0.2)
    except StartupError as exc:
        if not getattr(exc, 'logged', False):
            _log_error(node, name, str(exc))
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        _ignore_signals()           # a second Ctrl-C during close() must not abort it
        _close(node, executor)
        rclpy.try_shutdown()
        _restore(previous, restore_signals)
    return code


def _close(node: Node | None, executor) -> None:
    """``node.close()`` (when it has one), then the executor and the node destroyed while the
    context is still valid."""
    if node is not None:
        close = getattr(node, 'close', None)
        if callable(close):
            try:
                close()
            except Exception as exc:  # noqa: BLE001 - still shut down
                node.get_logger().warning(f'close failed: {exc}')
    if executor is not None:
        try:
            executor.shutdown(timeout_sec=1.0)
        except Exception:  # noqa: BLE001 - shutting down anyway
            pass
    if node is not None:
        node.destroy_node()
    del executor
    gc.collect()                    # the C++ executor and entities go now, signals ignored


def _restore(previous: dict, restore: bool) -> None:
    if restore:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    else:
        _ignore_signals()
