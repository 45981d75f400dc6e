"""pytest fixtures of the workspace suites."""

import pytest


@pytest.fixture(autouse=True)
def _release_ros_domains():
    """Give back the ROS domain ids a test leased (``stack_support.private_env``) at its end.

    The test has stopped its processes by then (their ``finally`` blocks run first).
    """
    yield
    import stack_support
    while stack_support.LEASES:
        stack_support.LEASES.pop().release()
