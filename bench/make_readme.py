"""Refresh the results section of ``bench/README.md`` from ``bench/results/*.json``.

The text between ``<!-- results:begin -->`` and ``<!-- results:end -->`` is replaced by the
machine description and every benchmark's table; the rest of the file is kept as written.
"""

import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, 'results')
README = os.path.join(HERE, 'README.md')
BEGIN, END = '<!-- results:begin -->', '<!-- results:end -->'
ORDER = ('controller', 'simulator', 'profile', 'ros_stack', 'realtime', 'bridge',
         'campaign')


def load():
    out = {}
    for name in ORDER:
        path = os.path.join(RESULTS, f'{name}.json')
        if os.path.isfile(path):
            with open(path, 'r', encoding='utf-8') as stream:
                out[name] = json.load(stream)
    return out


def machine_line(m):
    return (f'{m.get("date_utc")} UTC, {m.get("cpu")} x {m.get("cores")} cores, '
            f'{m.get("memory_gib")} GiB, {m.get("os")}, Python {m.get("python")}, numpy '
            f'{m.get("numpy", "-")}, load average at start {m.get("loadavg_at_start")}, '
            f'OPENBLAS_CORETYPE={m.get("OPENBLAS_CORETYPE")}')


def section(results):
    lines = [BEGIN, '']
    if not results:
        lines += ['No results yet: run `bench/run`.', '', END]
        return '\n'.join(lines)
    lines.append('Machine and time of each benchmark (shared 2-core machine: other jobs ran '
                 'beside it; every ratio compares runs made in the same process and minute):')
    lines.append('')
    for name, res in results.items():
        lines.append(f'- `{name}`: {machine_line(res.get("machine", {}))}')
    for name, res in results.items():
        lines += ['', f'### {res.get("title", name)}', '', res.get('table', '(no table)')]
    lines += ['', END]
    return '\n'.join(lines)


def main():
    results = load()
    with open(README, 'r', encoding='utf-8') as stream:
        text = stream.read()
    if BEGIN not in text or END not in text:
        print(f'{README}: markers missing', file=sys.stderr)
        return 1
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    with open(README, 'w', encoding='utf-8') as stream:
        stream.write(head + section(results) + tail)
    return 0


if __name__ == '__main__':
    sys.exit(main())
