"""The closing count line of scripts/test (scripts/lib/junit_summary.py)."""

import os
import re
import subprocess
import sys

WS = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(WS, 'scripts', 'lib', 'junit_summary.py')

XML = """<?xml version="1.0" encoding="utf-8"?>
<testsuites><testsuite name="pytest" tests="5" failures="1" errors="1" skipped="1">
<testcase classname="a" name="ok1"/>
<testcase classname="a" name="ok2"/>
<testcase classname="a" name="bad"><failure message="x">x</failure></testcase>
<testcase classname="a" name="err"><error message="y">y</error></testcase>
<testcase classname="a" name="skip"><skipped message="z"/></testcase>
</testsuite></testsuites>
"""


def _run(*args):
    return subprocess.run([sys.executable, SCRIPT, *args], capture_output=True, text=True,
                          timeout=60)


def test_counts_and_plain_closing_line(tmp_path):
    (tmp_path / 'a.xml').write_text(XML)
    result = _run(str(tmp_path / '*.xml'))
    last = result.stdout.strip().splitlines()[-1]
    assert last == '2 passed, 2 failed'
    assert re.fullmatch(r'\d+ passed, \d+ failed', last)
    assert 'skipped: 1' in result.stdout
    assert result.returncode == 1


def test_all_passing_exits_zero_and_counts_extra_failures(tmp_path):
    (tmp_path / 'a.xml').write_text(
        '<testsuite tests="1"><testcase classname="a" name="ok"/></testsuite>')
    assert _run(str(tmp_path / 'a.xml')).returncode == 0
    result = _run('--extra-failed', '1', str(tmp_path / 'a.xml'))
    assert result.stdout.strip().splitlines()[-1] == '1 passed, 1 failed'
    assert result.returncode == 1


def test_no_results_is_not_a_failure(tmp_path):
    result = _run(str(tmp_path / 'missing-*.xml'))
    assert result.stdout.strip().splitlines()[-1] == '0 passed, 0 failed'
    assert result.returncode == 0
