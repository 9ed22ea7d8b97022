"""Shared pytest configuration and fixtures.

- ``pytest_configure`` gives the whole test session a private ROS domain (a random
  ``ROS_DOMAIN_ID`` unless one is set) with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, so
  tests never talk to another machine or to another session's nodes. Nothing is set up when a
  test module is imported.
- ``ros_context``: rclpy initialised once for the session (test/ros uses it).
- ``make_rig``: builds a ``node_harness.NodeRig`` (in-process nodes on one executor plus a test
  node) and destroys it after the test; ``NodeRig.spin`` / ``node_harness.spin`` are the
  spin-until helper.
- The terminal summary prints the fault-injection grand total over every module that used
  ``node_harness.FaultSummary``.

rclpy is imported only by the fixtures that need it: test/unit runs without ROS.
"""
from __future__ import annotations

import os
import random
import sys

import pytest


def pytest_configure(config):
    config.addinivalue_line(
        'markers', 'graph: integration tests that start the node graph as processes '
                   '(deselect with -m "not graph")')
    config.addinivalue_line(
        'markers', 'ros2tools: tests with the real ROS 2 tools (ros2 run/launch/topic/param/'
                   'lifecycle, colcon); skipped when they are not installed, failing under '
                   'CI=true (deselect with -m "not ros2tools")')
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(10, 200)))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


@pytest.fixture(scope='session')
def ros_context():
    """The default rclpy context, initialised for the session on its private domain."""
    import rclpy

    if not rclpy.ok():
        rclpy.init()
    yield rclpy.get_default_context()
    rclpy.try_shutdown()


@pytest.fixture
def make_rig(ros_context):
    """``make_rig(*nodes, cls=NodeRig, **kwargs)`` -> ``cls(*nodes, **kwargs)``, closed (its
    nodes destroyed) after the test. ``cls`` may be a test's own NodeRig subclass."""
    from node_harness import NodeRig

    rigs = []

    def make(*nodes, cls=NodeRig, **kwargs):
        rig = cls(*nodes, **kwargs)
        rigs.append(rig)
        return rig

    yield make
    for rig in reversed(rigs):
        rig.close()


def pytest_terminal_summary(terminalreporter):
    """The fault-injection grand total over every module that used node_harness.FaultSummary."""
    harness = sys.modules.get('node_harness')
    if harness is None:
        return
    n, injected, dropped, crashes, violations = harness.grand_total()
    if n:
        titles = ', '.join(s.title for s in harness.ALL_SUMMARIES if s.scenarios)
        terminalreporter.write_line(
            f'fault injection grand total ({titles}): {n} scenarios, {injected} messages '
            f'injected, {dropped} dropped, {crashes} crashes, {violations} limit violations')
