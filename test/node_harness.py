"""In-process node test harness: a private ROS domain, an executor, spin helpers, and the
fault-injection summary printed with ``pytest -s`` (the counts the issue notes quote)."""
from __future__ import annotations

import os
import random
import time
from dataclasses import dataclass, field

os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(10, 200)))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402


def spin(executor: SingleThreadedExecutor, seconds: float, until=None, step: float = 0.005):
    """Spin for ``seconds`` or until ``until()`` is true; returns whether ``until`` held."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=step)
        if until is not None and until():
            return True
    return until() if until is not None else True


def call(executor, client, request, timeout: float = 3.0):
    assert client.wait_for_service(timeout_sec=timeout), f'{client.srv_name} not available'
    fut = client.call_async(request)
    spin(executor, timeout, until=fut.done)
    assert fut.done(), f'{client.srv_name} did not answer'
    return fut.result()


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


def init_rclpy():
    if not rclpy.ok():
        rclpy.init()


def shutdown_rclpy():
    rclpy.try_shutdown()
