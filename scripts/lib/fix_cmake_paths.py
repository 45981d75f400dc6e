"""Rewrite the wheel builder's Python paths in the ROS 2 wheels' exported CMake files.

The ROS 2 Jazzy wheels on PyPI export CMake targets (``share/*/cmake/*Export.cmake``) that name
the wheel builder's interpreter, ``/opt/python/cp311-cp311/include/python3.11`` and its numpy
include dir. CMake then refuses to generate (``Imported target ... includes non-existent path``)
when a package of ours builds against them. This rewrites both paths to the running
interpreter's include dir and ``numpy.get_include()``. Idempotent: a file is rewritten only when
it still names a stale path; run it after every pip install of ROS wheels.

Usage: ``python fix_cmake_paths.py PREFIX`` (the venv root, which holds ``share/``).
"""

import glob
import os
import re
import sys
import sysconfig

# Any builder interpreter of the manylinux images: /opt/python/cpXY-cpXY[t]/...
_STALE_INCLUDE = re.compile(r'/opt/python/cp\d+-cp\d+t?/include/python\d+\.\d+t?')
_STALE_NUMPY = re.compile(
    r'/opt/python/cp\d+-cp\d+t?/lib/python\d+\.\d+t?/site-packages/numpy/(?:_core|core)/include')


def fix_prefix(prefix):
    """Rewrite stale paths under ``prefix/share``; return the list of files changed."""
    import numpy

    include = sysconfig.get_paths()['include']
    numpy_include = numpy.get_include()
    changed = []
    for path in glob.glob(os.path.join(prefix, 'share', '*', 'cmake', '*.cmake')):
        with open(path, 'r', encoding='utf-8', errors='surrogateescape') as stream:
            text = stream.read()
        if '/opt/python/' not in text:
            continue
        new = _STALE_NUMPY.sub(numpy_include, text)
        new = _STALE_INCLUDE.sub(include, new)
        if new != text:
            with open(path, 'w', encoding='utf-8', errors='surrogateescape') as stream:
                stream.write(new)
            changed.append(path)
    return changed


def main(argv=None):
    """Command-line entry: fix the prefix given as the only argument."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print('usage: fix_cmake_paths.py PREFIX', file=sys.stderr)
        return 2
    changed = fix_prefix(argv[0])
    if changed:
        print(f'fix_cmake_paths: rewrote stale wheel-builder paths in {len(changed)} files')
    return 0


if __name__ == '__main__':
    sys.exit(main())
