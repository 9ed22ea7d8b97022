"""Helpers for in-process node tests: the spin-until helper, a service call, the node rig (nodes
on one executor plus a test node, destroyed together) and the fault-injection summary printed
with ``pytest -s`` (the counts the issue notes quote).

Importing this module sets nothing up and does not import rclpy (test/unit uses FaultSummary);
the ROS context and its private domain come from test/conftest.py (``ros_context``,
``make_rig``).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Optional


def spin(executor: Any, seconds: float, until: Optional[Callable[[], bool]] = None,
         step: float = 0.005, on_error: Optional[Callable[[Exception], None]] = None) -> bool:
    """Spin ``executor`` for ``seconds`` or until ``until()`` is true; returns whether ``until``
    held (True when there is none). With ``on_error``, an exception escaping a callback is
    handed to it and spinning goes on; without, it propagates."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            executor.spin_once(timeout_sec=step)
        except Exception as exc:  # noqa: BLE001 - reported to on_error (a crash count)
            if on_error is None:
                raise
            on_error(exc)
        if until is not None and until():
            return True
    return until() if until is not None else True


def call(executor: Any, client: Any, request: Any, timeout: float = 3.0) -> Any:
    """Call a service through ``client`` and spin until it answers (asserts that it does)."""
    assert client.wait_for_service(timeout_sec=timeout), f'{client.srv_name} not available'
    fut = client.call_async(request)
    spin(executor, timeout, until=fut.done)
    assert fut.done(), f'{client.srv_name} did not answer'
    return fut.result()


class NodeRig:
    """The nodes under test and a test node (``self.node``, for the test's own publishers and
    subscriptions) on one ``SingleThreadedExecutor`` (``self.ex``).

    ``count_crashes``: an exception escaping a callback while spinning is counted in
    ``self.crashes`` instead of failing at once (fault-injection tests assert the count).
    ``close()`` closes (``node.close()`` where a node has one), removes and destroys every node;
    it runs once, however often it is called. Needs an initialised ROS context
    (the ``ros_context`` fixture).
    """

    def __init__(self, *nodes: Any, name: str = 'rig_test', count_crashes: bool = False,
                 step: float = 0.005) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.ex = SingleThreadedExecutor()
        self.node = rclpy.create_node(name)
        self.nodes: list[Any] = []
        self.crashes = 0
        self.count_crashes = count_crashes
        self.step = step
        self._closed = False
        for n in nodes:
            self.add(n)
        self.ex.add_node(self.node)

    def add(self, node: Any) -> Any:
        """Put one more node under test on the executor and, a lifecycle node with
        ``autostart``, bring it to active as ``run()`` does (``runtime.bring_up``); returns it."""
        from bip_ros.ros.runtime import bring_up

        self.nodes.append(node)
        self.ex.add_node(node)
        bring_up(node)
        return node

    def _crash(self, exc: Exception) -> None:
        self.crashes += 1

    def spin(self, seconds: float, until: Optional[Callable[[], bool]] = None) -> bool:
        """``spin`` on this rig's executor (crashes counted when ``count_crashes``)."""
        return spin(self.ex, seconds, until, step=self.step,
                    on_error=self._crash if self.count_crashes else None)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for n in self.nodes:
            close = getattr(n, 'close', None)
            if callable(close):
                close()
        for n in (*self.nodes, self.node):
            self.ex.remove_node(n)
            n.destroy_node()
        self.ex.shutdown()


@dataclass
class Scenario:
    name: str
    injected: int = 0
    dropped: int = 0
    crashes: int = 0
    violations: int = 0


#: every FaultSummary of the session, for the grand total (conftest.pytest_terminal_summary)
ALL_SUMMARIES: list['FaultSummary'] = []


@dataclass
class FaultSummary:
    """Collects fault-injection counts across a module; ``print_table`` at module teardown."""

    scenarios: list[Scenario] = field(default_factory=list)
    title: str = ''

    def __post_init__(self) -> None:
        ALL_SUMMARIES.append(self)

    def add(self, name: str, injected: int, dropped: int = 0, crashes: int = 0,
            violations: int = 0) -> Scenario:
        s = Scenario(name, injected, dropped, crashes, violations)
        self.scenarios.append(s)
        return s

    def print_table(self, title: str) -> None:
        self.title = title
        if not self.scenarios:
            return
        print(f'\n=== fault injection summary: {title} ===')
        print(f'{"scenario":44s} {"injected":>9s} {"dropped":>8s} {"crashes":>8s} '
              f'{"violations":>10s}')
        for s in self.scenarios:
            print(f'{s.name:44s} {s.injected:9d} {s.dropped:8d} {s.crashes:8d} '
                  f'{s.violations:10d}')
        tot = [sum(getattr(s, k) for s in self.scenarios)
               for k in ('injected', 'dropped', 'crashes', 'violations')]
        print(f'{"TOTAL (" + str(len(self.scenarios)) + " scenarios)":44s} {tot[0]:9d} '
              f'{tot[1]:8d} {tot[2]:8d} {tot[3]:10d}')


def grand_total() -> tuple[int, int, int, int, int]:
    """(scenarios, injected, dropped, crashes, violations) over every summary of the session."""
    sc = [s for summ in ALL_SUMMARIES for s in summ.scenarios]
    return (len(sc), *(sum(getattr(s, k) for s in sc)
                       for k in ('injected', 'dropped', 'crashes', 'violations')))
