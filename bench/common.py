"""Shared helpers of the benchmarks: statistics, machine description, tables, JSON results.

Every benchmark prints a plain-text table and writes ``bench/results/<name>.json`` with the
machine it ran on. Nothing here is a pass/fail test: the numbers are reports.
"""

import datetime
import json
import os
import platform
import sys
import time

BENCH_DIR = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(BENCH_DIR)
RESULTS_DIR = os.environ.get('PADUAV_BENCH_RESULTS', os.path.join(BENCH_DIR, 'results'))


_LEASE = []


def private_domain_id():
    """A ROS_DOMAIN_ID for one benchmark run, leased in 215-232 (away from the tests' 1-101).

    A lease (``paduav_control.domain_lease``: a lock file per id shared by every run on the
    host) cannot clash with another run; a benchmark's runs are sequential, so taking a new id
    gives the previous one back. Fast DDS uses UDP ports 7400 + 250 * domain + ...: for 215-232
    they lie above Linux's ephemeral range (32768-60999), so no ephemeral port can clash.
    """
    from paduav_control.domain_lease import lease_domain
    while _LEASE:
        _LEASE.pop().release()
    _LEASE.append(lease_domain(pool=range(215, 233)))
    return _LEASE[-1].domain_id


def run_logged(argv, env, log_path, timeout):
    """Run ``argv`` (own session) with its output in ``log_path``; returns the exit code.

    Past ``timeout`` [s] the process group gets SIGINT, then SIGKILL 20 s later; the code is
    then the string ``'timeout (<code>)'``.
    """
    import signal
    import subprocess
    with open(log_path, 'w', encoding='utf-8') as log:
        proc = subprocess.Popen(argv, env=env, stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True)
        try:
            return proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGINT)
            try:
                code = proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                code = proc.wait()
            return f'timeout ({code})'


def make_executor(kind):
    """An rclpy executor: ``'events'`` (rclpy.experimental.EventsExecutor) or ``'single'``."""
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor()


def percentile(sorted_values, q):
    """The ``q``-quantile (0..1) of already sorted values, linear interpolation."""
    n = len(sorted_values)
    if n == 0:
        return float('nan')
    pos = q * (n - 1)
    lo = int(pos)
    hi = min(lo + 1, n - 1)
    frac = pos - lo
    return sorted_values[lo] * (1.0 - frac) + sorted_values[hi] * frac


def summary(values, scale=1.0):
    """Median, p90, p99, mean, min, max and count of ``values`` times ``scale``."""
    s = sorted(v * scale for v in values)
    n = len(s)
    if n == 0:
        return {'n': 0}
    return {'n': n, 'median': percentile(s, 0.5), 'p90': percentile(s, 0.9),
            'p99': percentile(s, 0.99), 'mean': sum(s) / n, 'min': s[0], 'max': s[-1]}


def _read(path):
    try:
        with open(path, 'r', encoding='utf-8') as stream:
            return stream.read()
    except OSError:
        return ''


def machine_info():
    """What the numbers came from: CPU, cores, load, Python, numpy and its BLAS settings."""
    cpu = ''
    for line in _read('/proc/cpuinfo').splitlines():
        if line.startswith('model name'):
            cpu = line.split(':', 1)[1].strip()
            break
    mem_kb = 0
    for line in _read('/proc/meminfo').splitlines():
        if line.startswith('MemTotal:'):
            mem_kb = int(line.split()[1])
    info = {
        'date_utc': datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M:%S'),
        'hostname': platform.node(),
        'cpu': cpu,
        'cores': os.cpu_count(),
        'memory_gib': round(mem_kb / 1048576.0, 1),
        'os': platform.platform(),
        'python': sys.version.split()[0],
        'executable': sys.executable,
        'loadavg_at_start': [round(x, 2) for x in os.getloadavg()],
        'OPENBLAS_CORETYPE': os.environ.get('OPENBLAS_CORETYPE'),
    }
    try:
        import numpy
        info['numpy'] = numpy.__version__
    except ImportError:
        pass
    return info


def fmt(x, digits=1):
    """Format a number for a table (``-`` for None/NaN)."""
    if x is None:
        return '-'
    if isinstance(x, str):
        return x
    if x != x:
        return '-'
    if isinstance(x, int):
        return str(x)
    return f'{x:.{digits}f}'


def table(headers, rows):
    """Render rows (lists of strings) as a GitHub-flavoured Markdown table."""
    cells = [list(map(str, headers))] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    lines = []
    for k, r in enumerate(cells):
        lines.append('| ' + ' | '.join(c.ljust(widths[i]) for i, c in enumerate(r)) + ' |')
        if k == 0:
            lines.append('|' + '|'.join('-' * (w + 2) for w in widths) + '|')
    return '\n'.join(lines)


def write_result(name, result):
    """Write ``results/<name>.json`` (machine info added) and return its path."""
    os.makedirs(RESULTS_DIR, exist_ok=True)
    result = dict(result)
    result.setdefault('benchmark', name)
    result.setdefault('machine', machine_info())
    path = os.path.join(RESULTS_DIR, f'{name}.json')
    tmp = path + '.tmp'
    with open(tmp, 'w', encoding='utf-8') as stream:
        json.dump(result, stream, indent=2, default=_json_default)
        stream.write('\n')
    os.replace(tmp, path)
    return path


def _json_default(x):
    if hasattr(x, 'tolist'):
        return x.tolist()
    if hasattr(x, 'item'):
        return x.item()
    return str(x)


def emit(name, title, text, result):
    """Print a benchmark's table and write its JSON (the table text is stored too)."""
    result = dict(result)
    result['table'] = text
    result['title'] = title
    path = write_result(name, result)
    print(f'\n## {title}\n')
    print(text)
    print(f'\n(written {os.path.relpath(path, REPO)})', flush=True)
    return path


class Stopwatch:
    """Wall and process CPU time of a block."""

    def __enter__(self):
        self.wall0 = time.perf_counter()
        self.cpu0 = time.process_time()
        return self

    def __exit__(self, *exc):
        self.wall = time.perf_counter() - self.wall0
        self.cpu = time.process_time() - self.cpu0
        return False
