"""Print ``name==version`` for every distribution that pip installed in this interpreter.

Unlike ``pip freeze`` it leaves out the metadata folders that the ROS wheels carry inside
them (``std_msgs``, ``rclpy``, ...: no INSTALLER file), which are not installable on their own,
and pip/setuptools themselves.
"""

import importlib.metadata
import sys

_SKIP = {'pip', 'setuptools', 'wheel'}


def main():
    """Write the lock lines, sorted case-insensitively, to stdout."""
    pins = {}
    for dist in importlib.metadata.distributions():
        name = dist.metadata['Name']
        if not name or name.lower() in _SKIP:
            continue
        if (dist.read_text('INSTALLER') or '').strip() != 'pip':
            continue
        pins[name.lower()] = f'{name}=={dist.version}'
    for key in sorted(pins):
        print(pins[key])
    return 0


if __name__ == '__main__':
    sys.exit(main())
