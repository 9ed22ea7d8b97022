"""Operator actions over ROS: the driver's gate on its safety parameters and the client that
``bip-ros operator reset-estop`` uses (the token itself: :mod:`bip_ros.control.operator`).

:func:`guard_parameters` refuses a run-time change of the named parameters unless an operator
token is present (``ros2 param set /pam_driver ramp_time_s 60`` from any peer is refused;
after ``bip-ros operator unlock`` on the robot PC it is accepted while the token is fresh).
:func:`call_trigger` calls a ``std_srvs/Trigger`` service from a private context.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Iterable

from rcl_interfaces.msg import SetParametersResult

from bip_ros.control.operator import check_token

__all__ = ['guard_parameters', 'call_trigger']


def guard_parameters(node: Any, names: Iterable[str], path: Callable[[], Path]) -> None:
    """Refuse run-time changes of ``names`` on ``node`` without a valid operator token at
    ``path()`` (the reason says how to get one)."""
    gated = frozenset(names)

    def on_set(params) -> SetParametersResult:
        touched = sorted(p.name for p in params if p.name in gated)
        if not touched:
            return SetParametersResult(successful=True)
        ok, why = check_token(path())
        if ok:
            node.get_logger().warning(f'operator changed {", ".join(touched)}')
            return SetParametersResult(successful=True)
        reason = (f'{", ".join(touched)}: safety parameter, operator action: run '
                  f'`bip-ros operator unlock` on the robot PC first ({why})')
        node.get_logger().warning(f'refused: {reason}')
        return SetParametersResult(successful=False, reason=reason)

    node.add_on_set_parameters_callback(on_set)


def call_trigger(service: str, timeout_s: float = 5.0) -> tuple[bool, str]:
    """Call the ``std_srvs/Trigger`` service ``service`` once from a private rclpy context;
    (success, message). Raises TimeoutError when it is not there or does not answer."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from std_srvs.srv import Trigger

    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node('bip_ros_operator', context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        client = node.create_client(Trigger, service)
        if not client.wait_for_service(timeout_sec=timeout_s):
            raise TimeoutError(f'{service}: no such service within {timeout_s:g} s')
        future = client.call_async(Trigger.Request())
        ex.spin_until_future_complete(future, timeout_sec=timeout_s)
        if not future.done() or future.result() is None:
            raise TimeoutError(f'{service}: no answer within {timeout_s:g} s')
        res = future.result()
        return bool(res.success), str(res.message)
    finally:
        rclpy.try_shutdown(context=ctx)
