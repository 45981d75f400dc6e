"""Lint of the workspace-level Python (test/ and scripts/) under ruff.toml.

The packages' own code is linted by ``src/<pkg>/test/test_lint.py`` through ``colcon test``.
"""

import os
import subprocess
import sys

import pytest

WS = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_ruff_workspace_python():
    pytest.importorskip('ruff')
    result = subprocess.run(
        [sys.executable, '-m', 'ruff', 'check', '--no-cache', '--config',
         os.path.join(WS, 'ruff.toml'), '--output-format', 'concise',
         os.path.join(WS, 'test'), os.path.join(WS, 'scripts')],
        capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, (
        'ruff found problems (fix most with `ruff check --fix test scripts`):\n'
        + result.stdout + result.stderr)
