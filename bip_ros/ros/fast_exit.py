"""Ending a node process at once after :func:`bip_ros.ros.runtime.run` has shut down cleanly.

Once ``run()`` has closed the node (driver vented, bag closed), destroyed the executor and the
node and shut rclpy down (which finalizes rcutils logging: the ``~/.ros/log`` file is flushed
and closed), nothing is left to do but interpreter finalization: module teardown, C++
destructors of the rclpy/Fast DDS bindings. Under load that took 0.2-2.9 s per node (see
``bench/node_exit.py``), enough for ``ros2 launch`` to SIGKILL nodes after its 10 s. So when a
node runs as its own process, :func:`exit_now` destroys rclpy's default context (the Fast
DDS participant and its ``/dev/shm`` segments go), flushes Python's and C's output streams,
runs the ``atexit`` handlers (Python logging among them) and leaves with ``os._exit(code)``.

It applies only when :func:`own_process` says so: ``run()`` called from a node's ``main()``
(or directly) at the top level of the ``__main__`` module, with no argument list, on the main
thread: the console script, the ``ros2 run`` / launch_ros wrapper in ``lib/bip_ros`` and
``python -m bip_ros.ros.nodes.<node>`` all call it so. A test calling ``main()`` or ``run()``
from a function goes on as before. ``BIP_ROS_FAST_EXIT=0`` turns it off. It is skipped too
while a non-daemon Python thread is still alive (normal finalization would wait for it).
"""
from __future__ import annotations

import atexit
import os
import sys
import threading
from types import FrameType

ENV = 'BIP_ROS_FAST_EXIT'


def enabled(environ=os.environ) -> bool:
    """False when ``BIP_ROS_FAST_EXIT`` is ``0`` / ``false`` / ``no`` / ``off``."""
    return environ.get(ENV, '1').strip().lower() not in ('0', 'false', 'no', 'off')


def _is_main_module_top(frame: FrameType | None) -> bool:
    return (frame is not None and frame.f_code.co_name == '<module>'
            and frame.f_globals.get('__name__') == '__main__')


def own_process(caller: FrameType | None, args_given: bool) -> bool:
    """Whether ``run()``, whose caller's frame is ``caller``, was started as the process's
    own entry point: ``caller`` is the top level of ``__main__``, or a function called from
    there (a node's ``main()``); no explicit argument list; main thread."""
    if args_given or threading.current_thread() is not threading.main_thread():
        return False
    if _is_main_module_top(caller):
        return True
    return caller is not None and _is_main_module_top(caller.f_back)


def _other_live_threads() -> bool:
    main = threading.main_thread()
    return any(t.is_alive() and not t.daemon and t is not main for t in threading.enumerate())


def _flush_py_streams() -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            if stream is not None:
                stream.flush()
        except (OSError, ValueError):
            pass


def _flush_c_stdio() -> None:
    """fflush(NULL): rcutils console output written through C stdio (e.g. with
    ``RCUTILS_LOGGING_USE_STDOUT=1``) would otherwise be lost by ``os._exit``."""
    try:
        import ctypes
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


def _destroy_rcl_context() -> None:
    """Destroy rclpy's default context (rcl/rmw context fini): ``try_shutdown`` leaves the
    Fast DDS participant alive until the context object is collected, and a participant that
    is never destroyed leaves its shared-memory segments in ``/dev/shm``."""
    try:
        import gc

        from rclpy.utilities import get_default_context
        gc.collect()
        get_default_context().destroy()
    except Exception:  # noqa: BLE001 - the process ends anyway
        pass


def exit_now(code: int) -> None:
    """Destroy the rcl context, flush, run the ``atexit`` handlers, ``os._exit(code)``.
    Never returns."""
    _destroy_rcl_context()
    _flush_py_streams()
    try:
        atexit._run_exitfuncs()
    finally:
        _flush_py_streams()
        _flush_c_stdio()
        os._exit(code)


def maybe_exit(code: int, caller: FrameType | None, args_given: bool) -> int:
    """:func:`exit_now` when enabled, :func:`own_process` and no other live non-daemon
    thread; else returns ``code``."""
    if enabled() and own_process(caller, args_given) and not _other_live_threads():
        exit_now(code)
    return code
