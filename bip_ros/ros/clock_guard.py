"""Refuse time-source parameters on the nodes whose safety timing runs on the monotonic clock.

``pam_driver`` and ``sim_plant`` time their watchdogs, ramps and plant steps with
``time.monotonic()``; a node clock switched to ``/clock`` (``use_sim_time``) would stamp their
messages with a frozen or foreign time, so their peers drop everything they send while
their own diagnostics look healthy. :func:`refuse_time_source` makes ``use_sim_time`` true at
start-up a one-line start-up error (exit 2) and refuses any run-time change with the reason.
"""
from __future__ import annotations

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node

from bip_ros.ros.runtime import StartupError

__all__ = ['TIME_SOURCE_PARAMS', 'refuse_time_source']

TIME_SOURCE_PARAMS = ('use_sim_time',)


def refuse_time_source(node: Node) -> None:
    """Raise :class:`StartupError` if ``use_sim_time`` is true now; refuse it at run time.

    Call from the constructor, after the node's own parameters are declared. The run-time
    refusal is registered in front of rclpy's own time-source callback, so a refused value
    never reaches the node's clock.
    """
    name = node.get_name()
    why = (f'{name} runs its watchdogs and ramps on the monotonic clock; a time source '
           f'(/clock) would freeze or shift its stamps (docs/SAFETY.md)')
    for param in TIME_SOURCE_PARAMS:
        if node.has_parameter(param) and node.get_parameter(param).value is True:
            raise StartupError(f'parameter {param!r}: refused: {why}')

    def on_set(params) -> SetParametersResult:
        for prm in params:
            if prm.name in TIME_SOURCE_PARAMS:
                return SetParametersResult(successful=False,
                                           reason=f'{prm.name}: refused: {why}')
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
