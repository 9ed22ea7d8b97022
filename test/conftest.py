"""Shared pytest configuration and fixtures.

- ``pytest_configure`` gives the whole test session a private ROS domain (a random
  ``ROS_DOMAIN_ID`` unless one is set) with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, so
  tests never talk to another machine or to another session's nodes. Nothing is set up when a
  test module is imported.
- ``ros_context``: rclpy initialised once for the session (test/ros uses it).
- ``make_rig``: builds a ``node_harness.NodeRig`` (in-process nodes on one executor plus a test
  node) and destroys it after the test; ``NodeRig.spin`` / ``node_harness.spin`` are the
  spin-until helper.
- ``shared_data``: the path of a data set in the ``shared`` folder next to the checkout (not
  part of the repository); a test that needs a missing one skips, and fails under ``CI=true``.
- The terminal summary prints the fault-injection grand total over every module that used
  ``node_harness.FaultSummary``.

rclpy is imported only by the fixtures that need it: test/unit runs without ROS.
"""
from __future__ import annotations

import os
import random
import sys
from pathlib import Path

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


#: data that is not part of the repository lives in ``shared`` next to the checkout
SHARED = Path(__file__).resolve().parents[2] / 'shared'


def in_ci() -> bool:
    """True under continuous integration (``CI`` set to true/1/yes)."""
    return os.environ.get('CI', '').strip().lower() in ('true', '1', 'yes')


def require_shared(*parts: str, what: str) -> Path:
    """``SHARED/parts...``; when it is missing the test skips, or fails under ``CI=true``
    (a CI run must not pass by skipping what it was meant to check). ``what`` names the data."""
    path = SHARED.joinpath(*parts)
    if path.exists():
        return path
    msg = f'needs {what} (not in the repository): {path} is missing'
    if in_ci():
        pytest.fail(f'{msg} -- CI=true, so this is a failure, not a skip', pytrace=False)
    pytest.skip(msg)


@pytest.fixture
def shared_data():
    """``shared_data(*parts, what=...)`` -> the path, see :func:`require_shared`."""
    return require_shared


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
