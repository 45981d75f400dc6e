"""ROS domain ids leased through lock files, so that concurrent runs on one host never share one.

DDS discovery is per ``ROS_DOMAIN_ID``: two test suites (or benchmarks) on the same machine that
pick the same id see each other's topics (a stray command of another run is "late", a plant
waits for the wrong graph). A random id in 1-100 clashes with a probability of about 1 % per
pair of concurrent runs and per test; a lease cannot clash.

A lease is an exclusive ``flock(2)`` on ``<lock dir>/<id>.lock``, held as long as the file
descriptor is open: released by :meth:`DomainLease.release`, at process exit, or by the kernel
when the process dies, so a crashed run never leaks its id. ``scripts/test`` takes its own id the
same way with ``flock(1)`` (the same kernel lock), so the workspace suites, the packages' suites,
the benchmarks and other work trees on the host all draw from one pool.

The pool is 1-101: the ids whose Fast DDS / Cyclone DDS port range (7400 + 250 id + ...) stays
below the Linux ephemeral ports (32768 and up). Id 0, the default, is left to interactive use.
"""

import fcntl
import os

POOL = range(1, 102)
LOCK_DIR_ENV = 'PADUAV_DOMAIN_LOCK_DIR'
DEFAULT_LOCK_DIR = '/tmp/paduav-ros-domains'


class NoFreeDomain(RuntimeError):
    """Every id of the pool is leased by another run on this host."""


class DomainLease:
    """An exclusive lease of ROS domain ``domain_id`` (the lock file stays open until release).

    Use as a context manager or call :meth:`release`; ``int(lease)`` is the id.
    """

    def __init__(self, domain_id, fd, path):
        self.domain_id = int(domain_id)
        self.path = path
        self._fd = fd

    def __int__(self):
        return self.domain_id

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()

    @property
    def held(self):
        """True until :meth:`release`."""
        return self._fd is not None

    def release(self):
        """Give the id back (idempotent)."""
        if self._fd is not None:
            os.close(self._fd)  # closing the last descriptor drops the flock
            self._fd = None


def lock_dir():
    """Directory of the lock files: ``$PADUAV_DOMAIN_LOCK_DIR`` or /tmp/paduav-ros-domains."""
    return os.environ.get(LOCK_DIR_ENV) or DEFAULT_LOCK_DIR


def try_lease(domain_id, directory=None):
    """Lease ``domain_id`` if no other holder has it; returns a :class:`DomainLease` or None."""
    directory = directory or lock_dir()
    os.makedirs(directory, exist_ok=True)
    path = os.path.join(directory, f'{int(domain_id)}.lock')
    fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    return DomainLease(domain_id, fd, path)


def lease_domain(pool=POOL, directory=None, start=None):
    """Lease the first free id of ``pool``, scanning from ``start`` (default: from the pid).

    Starting from a pid-derived position spreads concurrent runs over the pool, so they rarely
    contend for the same lock file; correctness does not depend on it.

    Raises
    ------
    NoFreeDomain
        When every id of the pool is held.
    """
    ids = list(pool)
    if not ids:
        raise NoFreeDomain('empty pool of ROS domain ids')
    first = (os.getpid() if start is None else int(start)) % len(ids)
    for k in range(len(ids)):
        lease = try_lease(ids[(first + k) % len(ids)], directory)
        if lease is not None:
            return lease
    raise NoFreeDomain(f'every ROS domain id in {ids[0]}-{ids[-1]} is leased '
                       f'(lock files in {directory or lock_dir()})')
