"""Shared pytest configuration."""


def pytest_configure(config):
    config.addinivalue_line(
        'markers', 'graph: integration tests that start the node graph as processes '
                   '(deselect with -m "not graph")')
