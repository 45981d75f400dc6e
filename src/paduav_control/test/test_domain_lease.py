"""ROS domain leases (``paduav_control.domain_lease``): concurrent holders never share an id."""

import subprocess
import sys

import pytest

from paduav_control.domain_lease import lease_domain, NoFreeDomain, try_lease


def test_two_leases_never_share_an_id_and_a_released_id_is_free_again(tmp_path):
    a = lease_domain(pool=range(1, 4), directory=str(tmp_path), start=0)
    b = lease_domain(pool=range(1, 4), directory=str(tmp_path), start=0)
    assert (a.domain_id, b.domain_id) == (1, 2)
    assert try_lease(1, str(tmp_path)) is None
    a.release()
    assert not a.held
    a.release()  # idempotent
    with try_lease(1, str(tmp_path)) as again:
        assert int(again) == 1
    b.release()


def test_every_id_held_is_a_clear_error(tmp_path):
    held = [lease_domain(pool=range(5, 7), directory=str(tmp_path)) for _ in range(2)]
    with pytest.raises(NoFreeDomain, match='5-6'):
        lease_domain(pool=range(5, 7), directory=str(tmp_path))
    for lease in held:
        lease.release()


def test_a_lock_held_by_another_process_is_skipped_and_freed_when_it_dies(tmp_path):
    """Another process (as ``scripts/test`` with flock(1)) holds id 1; the kernel frees it."""
    code = ('import fcntl, os, sys, time\n'
            f'fd = os.open({str(tmp_path / "1.lock")!r}, os.O_RDWR | os.O_CREAT)\n'
            'fcntl.flock(fd, fcntl.LOCK_EX)\n'
            'print("held", flush=True)\n'
            'sys.stdin.read()\n')
    holder = subprocess.Popen([sys.executable, '-c', code], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == 'held'
        with lease_domain(pool=range(1, 3), directory=str(tmp_path), start=0) as lease:
            assert lease.domain_id == 2
    finally:
        holder.kill()  # dies without releasing anything
        holder.wait(timeout=30)
    with lease_domain(pool=range(1, 3), directory=str(tmp_path), start=0) as lease:
        assert lease.domain_id == 1
