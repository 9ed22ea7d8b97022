"""``/diagnostics`` publishing and rate measurement shared by every node."""
from __future__ import annotations

import time
from typing import TYPE_CHECKING, Callable

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from bip_ros.ros.qos import RELIABLE_QOS

if TYPE_CHECKING:
    from bip_ros.ros.inputs import InputSet


class Diagnostics:
    """Publishes ``/diagnostics`` periodically from registered status functions.

    Each function returns ``(level, message, values)`` with ``level`` one of
    ``DiagnosticStatus.OK/WARN/ERROR/STALE`` and ``values`` a dict shown as key/values.
    """

    OK, WARN, ERROR, STALE = (DiagnosticStatus.OK, DiagnosticStatus.WARN,
                              DiagnosticStatus.ERROR, DiagnosticStatus.STALE)

    def __init__(self, node: Node, period_s: float = 1.0) -> None:
        self._node = node
        self._items: list[tuple[str, Callable[[], tuple[int, str, dict]]]] = []
        self._pub = node.create_publisher(DiagnosticArray, '/diagnostics', RELIABLE_QOS)
        self._timer = node.create_timer(period_s, self.publish)

    def add(self, name: str, fn: Callable[[], tuple[int, str, dict]]) -> None:
        self._items.append((name, fn))

    def add_inputs(self, inputs: 'InputSet', extra: Callable[[], dict] | None = None) -> None:
        """The node's ``inputs`` status (:func:`inputs_status`), plus ``extra()`` values."""
        self.add('inputs', lambda: inputs_status(inputs, **(extra() if extra else {})))

    def publish(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self._node.get_clock().now().to_msg()
        for name, fn in self._items:
            try:
                level, text, values = fn()
            except Exception as exc:  # noqa: BLE001 - a diagnostics bug must not kill the node
                level, text, values = DiagnosticStatus.ERROR, f'diagnostics failed: {exc}', {}
            st = DiagnosticStatus(level=bytes([level]) if isinstance(level, int) else level,
                                  name=f'{self._node.get_name()}: {name}', message=text,
                                  hardware_id=self._node.get_name())
            st.values = [KeyValue(key=str(k), value=_fmt(v)) for k, v in values.items()]
            msg.status.append(st)
        self._pub.publish(msg)

    def destroy(self) -> None:
        self._node.destroy_timer(self._timer)
        self._node.destroy_publisher(self._pub)


def inputs_status(inputs: 'InputSet', **extra) -> tuple[int, str, dict]:
    """The one ``inputs`` status of every node: ``received <topic>``, ``accepted <topic>``,
    ``drops <topic>:<reason>``, ``drops total`` (then ``extra``); WARN once anything dropped."""
    values = inputs.values()
    total = values['drops total']
    accepted = sum(v for k, v in values.items() if k.startswith('accepted '))
    level = Diagnostics.WARN if total else Diagnostics.OK
    return level, f'{accepted} accepted, {total} dropped', {**values, **extra}


def _fmt(v) -> str:
    return f'{v:.6g}' if isinstance(v, float) else str(v)


class RateMeter:
    """Achieved rate over a sliding window of event times (for diagnostics and benches)."""

    def __init__(self, window: int = 200) -> None:
        self._t = np.zeros(window)
        self._n = 0

    def tick(self, t: float | None = None) -> None:
        self._t[self._n % self._t.size] = time.monotonic() if t is None else t
        self._n += 1

    @property
    def count(self) -> int:
        return self._n

    def rate(self) -> float:
        k = min(self._n, self._t.size)
        if k < 2:
            return 0.0
        ts = np.sort(self._t[:k])
        span = ts[-1] - ts[0]
        return (k - 1) / span if span > 0 else 0.0
