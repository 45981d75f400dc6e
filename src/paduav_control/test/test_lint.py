"""Lint of this package with ruff under the workspace's rules (ruff.toml at the repo root).

The rules are ament_flake8's (99 columns, single quotes, Google import order, pycodestyle,
pyflakes) plus pydocstyle with the numpy convention. Fix most findings with
``ruff check --fix src/<package>``.
"""

import os
import shutil
import subprocess
import sys

import pytest

PACKAGE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _find_config():
    here = PACKAGE_DIR
    while True:
        path = os.path.join(here, 'ruff.toml')
        if os.path.isfile(path):
            return path
        parent = os.path.dirname(here)
        if parent == here:
            return None
        here = parent


def _ruff_command():
    try:
        import ruff  # noqa: F401  (the pip package; `python -m ruff` runs its binary)
        return [sys.executable, '-m', 'ruff']
    except ImportError:
        exe = shutil.which('ruff')
        return [exe] if exe else None


def test_ruff():
    command = _ruff_command()
    if command is None:
        pytest.fail('ruff is not installed: run scripts/setup (or scripts/test)')
    config = _find_config()
    assert config, f'no ruff.toml above {PACKAGE_DIR}'
    result = subprocess.run(
        command + ['check', '--no-cache', '--config', config, '--output-format', 'concise',
                   PACKAGE_DIR],
        capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, (
        f'ruff found problems (fix most with `ruff check --fix {PACKAGE_DIR}`):\n'
        + result.stdout + result.stderr)
