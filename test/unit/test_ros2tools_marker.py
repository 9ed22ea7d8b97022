"""The ``ros2tools`` tests (test/tools, issue 16): every one carries the marker (so
``-m "not ros2tools"`` deselects them all), and without the real ROS 2 tools they skip with a
reason that says what is missing and where the tools come from; under ``CI=true`` they fail
instead of skipping."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

TOOLS = Path(__file__).resolve().parents[1] / 'tools'


@pytest.fixture
def te(monkeypatch):
    monkeypatch.syspath_prepend(str(TOOLS))
    import tools_env
    return tools_env


def _no_tools(monkeypatch, te, wheels: Path) -> None:
    import importlib.util
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, 'find_spec',
                        lambda name, *a: None if name == 'ros2cli' else real(name, *a))
    monkeypatch.setattr(te, 'WHEELS', wheels)


def test_the_skip_reason_names_what_is_missing_on_a_users_clone(te, monkeypatch, tmp_path):
    _no_tools(monkeypatch, te, tmp_path / 'absent')
    monkeypatch.delenv('CI', raising=False)
    why = te.tools_missing()
    assert 'ros2cli' in why and 'not installed' in why and 'absent' in why, why
    with pytest.raises(pytest.skip.Exception, match='ros2cli'):
        te.require_tools()


def test_with_the_wheels_beside_the_clone_the_reason_says_run_make(te, monkeypatch, tmp_path):
    _no_tools(monkeypatch, te, tmp_path)
    assert 'run make' in te.tools_missing()


def test_under_ci_a_missing_tool_fails_instead_of_skipping(te, monkeypatch, tmp_path):
    _no_tools(monkeypatch, te, tmp_path / 'absent')
    monkeypatch.setenv('CI', 'true')
    with pytest.raises(pytest.fail.Exception, match='CI=true'):
        te.require_tools()


def test_every_tools_test_is_marked_ros2tools():
    def collected(*extra: str) -> int:
        res = subprocess.run([sys.executable, '-m', 'pytest', '--collect-only', '-q',
                              '-p', 'no:cacheprovider', str(TOOLS), *extra],
                             capture_output=True, text=True, timeout=300,
                             cwd=TOOLS.parents[1])
        return sum(1 for ln in res.stdout.splitlines() if '::' in ln)

    total = collected()
    assert total > 20
    assert collected('-m', 'ros2tools') == total
    assert collected('-m', 'not ros2tools') == 0
