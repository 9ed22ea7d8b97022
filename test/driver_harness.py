"""The pam_driver bench parts that test/ros shares: the driver's test parameters and the test
node's /pam/reference feed.

- :func:`driver_overrides`: the driver's parameter overrides of a test (quick recovery and
  ramp: ``recover_hold_s`` 0.2 s, ``ramp_time_s`` 0.5 s; ``backend`` internal), plus the
  test's own; a value of None leaves that parameter at its default.
- :class:`ReferenceFeed`: a mix-in for a :class:`node_harness.NodeRig` that has ``driver``
  and ``ref_pub``: stamped references at a fixed rate while spinning (``publish_refs``), and
  "publish in 0.1 s rounds until the driver is OK" (``follow_until_ok``) or "... and its
  target is there" (``follow``). Under CPU steal a late reference is sent late, never as a burst (the driver's
  flood guard would count a burst).

Needs rclpy: test/ros only (``ros_context``).
"""
from __future__ import annotations

import time
from typing import Any, Callable, Optional

import numpy as np

from bip_ros.control.watchdog import SafetyState
from bip_ros.ros.convert import joint_state, now_sec, sec_to_stamp

#: the parameters every driver test bench sets (quick recovery, short ramp to safe)
DRIVER_TEST_PARAMS = {'backend': 'internal', 'recover_hold_s': 0.2, 'ramp_time_s': 0.5}


def driver_overrides(**params: Any) -> list:
    """``parameter_overrides`` for a test's PamDriver: :data:`DRIVER_TEST_PARAMS` updated by
    ``params`` (None: that parameter keeps its default)."""
    from rclpy.parameter import Parameter

    merged = {**DRIVER_TEST_PARAMS, **params}
    return [Parameter(k, value=v) for k, v in merged.items() if v is not None]


class ReferenceFeed:
    """References from the rig's test node to its driver (see the module doc)."""

    driver: Any
    ref_pub: Any
    node: Any
    ex: Any

    def publish_refs(self, values, seconds: float, rate: float = 10.0,
                     until: Optional[Callable[[], bool]] = None, step: float = 0.005) -> bool:
        """Publish ``values`` (one per muscle, stamped now) at ``rate`` for ``seconds`` while
        spinning; with ``until``, stop as soon as it holds. Returns ``until()`` (True without)."""
        names = self.driver.muscles.names
        end, nxt = time.monotonic() + seconds, 0.0
        while time.monotonic() < end:
            if time.monotonic() >= nxt:
                self.ref_pub.publish(joint_state(names, values, sec_to_stamp(now_sec(self.node))))
                nxt = time.monotonic() + 1.0 / rate
            self.ex.spin_once(timeout_sec=step)
            if until is not None and until():
                return True
        return until() if until is not None else True

    def follow_until_ok(self, values, timeout: float = 5.0) -> bool:
        """References in 0.1 s rounds until the supervisor is OK (a CPU stall on a loaded
        machine can trip the watchdogs for a moment; that is the intended behaviour)."""
        return self._rounds(values, timeout, 0.005, lambda: (
            self.driver.supervisor.state is SafetyState.OK))

    def follow(self, values, timeout: float = 6.0, step: float = 0.005) -> bool:
        """References in 0.1 s rounds until the driver follows them: state OK and its target
        there (1 Pa)."""
        d = self.driver
        return self._rounds(values, timeout, step, lambda: (
            d.supervisor.state is SafetyState.OK and d.last_target is not None
            and np.allclose(d.last_target, values, atol=1.0)))

    def _rounds(self, values, timeout: float, step: float, done: Callable[[], bool]) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.publish_refs(values, 0.1, step=step)
            if done():
                return True
        return False
