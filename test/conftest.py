"""Shared pytest configuration."""
import sys


def pytest_configure(config):
    config.addinivalue_line(
        'markers', 'graph: integration tests that start the node graph as processes '
                   '(deselect with -m "not graph")')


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
