"""Count test results in JUnit XML files and print one line per file and a closing total.

Usage: ``python junit_summary.py [--extra-failed N] FILE_OR_GLOB...``. The closing line is
exactly ``<passed> passed, <failed> failed`` (errors count as failed; skipped are printed on the
line before). Exit status 0 when nothing failed, 1 otherwise, 2 when a file is not JUnit XML.
"""

import argparse
import glob
import sys
import xml.etree.ElementTree as ET


def count_file(path):
    """Return ``(tests, failed, skipped)`` of one JUnit XML file (errors count as failed)."""
    root = ET.parse(path).getroot()
    suites = [root] if root.tag == 'testsuite' else root.iter('testsuite')
    tests = failed = skipped = 0
    for suite in suites:
        cases = suite.findall('testcase')
        if cases:
            for case in cases:
                tests += 1
                if case.find('failure') is not None or case.find('error') is not None:
                    failed += 1
                elif case.find('skipped') is not None:
                    skipped += 1
        else:  # a summary-only suite (no testcase children): trust its attributes
            tests += int(suite.get('tests', 0))
            failed += int(suite.get('failures', 0)) + int(suite.get('errors', 0))
            skipped += int(suite.get('skipped', 0))
    return tests, failed, skipped


def main(argv=None):
    """Print the per-file lines and the total; return the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--extra-failed', type=int, default=0,
                        help='failed steps that wrote no XML (e.g. a crashed test run)')
    parser.add_argument('--base', default='',
                        help='prefix stripped from the paths in the per-file lines')
    parser.add_argument('paths', nargs='*')
    args = parser.parse_args(argv)
    files = []
    for pattern in args.paths:
        files.extend(sorted(glob.glob(pattern, recursive=True)) or [])
    passed = failed = skipped = 0
    status = 0
    for path in dict.fromkeys(files):
        try:
            tests, bad, skip = count_file(path)
        except (ET.ParseError, ValueError) as exc:
            print(f'  {path}: not JUnit XML ({exc})')
            failed += 1
            status = 2
            continue
        name = path[len(args.base):].lstrip('/') if path.startswith(args.base) else path
        print(f'  {name}: {tests} tests, {bad} failed, {skip} skipped')
        passed += tests - bad - skip
        failed += bad
        skipped += skip
    failed += args.extra_failed
    print(f'skipped: {skipped}')
    print(f'{passed} passed, {failed} failed')
    if status:
        return status
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
