"""PADUAV plant simulator: multibody dynamics, sensors, scenario runner and the plant node."""

import pkgutil

# The compiled kernel `_physics` exists only where setup.py built it (install/, build/). When
# the source tree comes first on sys.path (colcon test runs pytest in the package's source
# directory; the benchmarks run on src/), extend_path lets `paduav_sim._physics` still be found
# in the installed copy of this package. Every other module resolves from the first directory.
__path__ = pkgutil.extend_path(__path__, __name__)
