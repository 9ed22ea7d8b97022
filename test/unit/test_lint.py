"""``ruff check`` finds nothing with the project's rule set (ruff.toml).

Without ruff the test skips locally and fails under CI (``CI=true``).
"""
from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_ruff_check_is_clean():
    if importlib.util.find_spec('ruff') is None:
        msg = 'ruff is not installed (pip install -r requirements-test.txt)'
        if os.environ.get('CI', '').lower() == 'true':
            pytest.fail(f'{msg}; CI must run this check')
        pytest.skip(msg)
    assert (ROOT / 'ruff.toml').is_file()
    proc = subprocess.run([sys.executable, '-m', 'ruff', 'check', '--no-cache',
                           '--output-format', 'concise', '.'],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    if proc.returncode:
        pytest.fail(f'ruff check found problems:\n{proc.stdout}{proc.stderr}', pytrace=False)
