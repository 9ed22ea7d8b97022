"""Invalid lifecycle transitions refused with a reason instead of killing the node.

rclpy's ``~/change_state`` service raises ``RCLError`` out of the executor for a transition
the state machine does not allow from the current state (``configure`` while active,
anything after ``shutdown``); the node then exits 1. :func:`guard_transitions` wraps that
service's callback: such a request is answered ``success: False`` and the reason (current
state, requested transition, the ones available) is logged as one warning line.
"""
from __future__ import annotations

from typing import Any

__all__ = ['guard_transitions', 'transition_refusal']


def transition_refusal(node: Any, transition_id: int, label: str = '') -> str | None:
    """None when ``transition_id`` (or ``label``) is available in ``node``'s current state,
    else the reason (one line)."""
    state = node._state_machine.current_state[1]
    available = node._state_machine.available_transitions   # [(id, label), ...]
    for tid, tlabel, *_ in available:
        if (label and tlabel == label) or (not label and tid == transition_id):
            return None
    names = ', '.join(t[1] for t in available) or 'none'
    what = label or f'id {transition_id}'
    return (f'{node.get_name()}: transition {what!r} refused in state {state!r} '
            f'(available: {names})')


def guard_transitions(node: Any) -> None:
    """Make ``node``'s ``~/change_state`` service refuse invalid transitions (module doc)."""
    service = getattr(node, '_service_change_state', None)
    if service is None:          # communication interface off: nothing reaches it remotely
        return
    inner = service.callback

    def guarded(request, response):
        why = transition_refusal(node, request.transition.id, request.transition.label)
        if why is not None:
            node.get_logger().warning(why)
            response.success = False
            return response
        try:
            return inner(request, response)
        except Exception as exc:  # noqa: BLE001 - the node must stay up; say why
            node.get_logger().error(f'{node.get_name()}: transition failed: '
                                    f'{type(exc).__name__}: {exc}')
            response.success = False
            return response

    service.callback = guarded
