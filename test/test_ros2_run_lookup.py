"""Every executable is found the way ``ros2 run <package> <executable>`` finds it, and starts.

``ros2 run`` resolves ``<prefix of package>/lib/<package>/<executable>`` through the ament
index (``ament_index_python.get_package_prefix``). The executables tested are the union of
those installed in ``lib/<pkg>/`` and the ``console_scripts`` entry points declared in each
``src/<pkg>/setup.py``, so a new entry point is tested as soon as it is added. Each one is
started with ``--help`` and must exit 0 and print something, without needing a ROS graph.

Needs the workspace built and sourced (``scripts/test`` does both); skipped otherwise.
"""

import ast
import os
import subprocess

import pytest

WS = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SRC = os.path.join(WS, 'src')
PACKAGES = ('paduav_control', 'paduav_sim')

# Planned executable -> module providing ``main``. A module that exists must have its entry
# point in setup.py (test_existing_node_modules_have_entry_points).
PLANNED = {
    'paduav_sim': {
        'scenario': 'paduav_sim.scenario',
        'plant_simulator': 'paduav_sim.plant_node',
        'campaign': 'paduav_sim.campaign',
    },
    'paduav_control': {
        name: f'paduav_control.nodes.{name}' for name in (
            'reference', 'position_controller', 'flatness_allocation', 'attitude_controller',
            'joint_tracker', 'stack', 'mavlink_bridge')
    },
}

HELP_TIMEOUT = 20.0  # s, per executable; importing rclpy and numpy takes about 1 s


def declared_entry_points(package, src=SRC):
    """Return ``{executable: 'module:function'}`` of ``console_scripts`` in setup.py (ast)."""
    path = os.path.join(src, package, 'setup.py')
    with open(path, 'r', encoding='utf-8') as stream:
        tree = ast.parse(stream.read(), path)
    found = {}
    for node in ast.walk(tree):
        if not isinstance(node, ast.Dict):
            continue
        for key, value in zip(node.keys, node.values):
            if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                for item in ast.literal_eval(value):
                    exe, target = (part.strip() for part in item.split('=', 1))
                    found[exe] = target
    return found


def _ament_prefix(package):
    packages = pytest.importorskip('ament_index_python.packages')
    try:
        return packages.get_package_prefix(package)
    except packages.PackageNotFoundError:
        pytest.fail(f'{package} is not in the ament index: build and source the workspace')


def installed_executables(package):
    """Executables in ``<prefix>/lib/<package>/`` (empty when the package is not indexed)."""
    try:
        from ament_index_python.packages import get_package_prefix, PackageNotFoundError
    except ImportError:
        return []
    try:
        lib = os.path.join(get_package_prefix(package), 'lib', package)
    except PackageNotFoundError:
        return []
    if not os.path.isdir(lib):
        return []
    return sorted(f for f in os.listdir(lib)
                  if os.path.isfile(os.path.join(lib, f)) and os.access(os.path.join(lib, f),
                                                                       os.X_OK))


def all_executables():
    """``(package, executable)`` pairs: installed ones plus those declared in setup.py."""
    pairs = set()
    for package in PACKAGES:
        pairs.update((package, exe) for exe in declared_entry_points(package))
        pairs.update((package, exe) for exe in installed_executables(package))
    return sorted(pairs)


def _module_file(module):
    parts = module.split('.')
    return os.path.join(SRC, parts[0], *parts) + '.py'


def test_entry_points_name_existing_modules_with_main():
    for package in PACKAGES:
        for exe, target in declared_entry_points(package).items():
            module, _, function = target.partition(':')
            path = _module_file(module)
            assert os.path.isfile(path), f'{package} {exe}: {path} does not exist'
            with open(path, 'r', encoding='utf-8') as stream:
                tree = ast.parse(stream.read(), path)
            names = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
            assert function in names, f'{package} {exe}: {module} defines no {function}()'


def test_existing_node_modules_have_entry_points():
    missing = []
    for package, planned in PLANNED.items():
        declared = declared_entry_points(package)
        for exe, module in planned.items():
            if os.path.isfile(_module_file(module)) and exe not in declared:
                missing.append(f"src/{package}/setup.py: add '{exe} = {module}:main'")
    assert not missing, '\n'.join(missing)


def test_checker_reads_entry_points_with_ast(tmp_path):
    pkg = tmp_path / 'demo'
    pkg.mkdir()
    (pkg / 'setup.py').write_text(
        "setup(entry_points={'console_scripts': ['a = demo.a:main', 'b=demo.b:run']})\n")
    assert declared_entry_points('demo', str(tmp_path)) == {'a': 'demo.a:main', 'b': 'demo.b:run'}


@pytest.mark.parametrize('package,executable', all_executables())
def test_ros2_run_lookup_and_help(package, executable):
    prefix = _ament_prefix(package)
    path = os.path.join(prefix, 'lib', package, executable)
    assert os.path.isfile(path), (
        f'`ros2 run {package} {executable}` would fail: no {path} (rebuild the workspace)')
    assert os.access(path, os.X_OK), f'{path} is not executable'
    try:
        result = subprocess.run([path, '--help'], capture_output=True, text=True,
                                timeout=HELP_TIMEOUT, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        pytest.fail(f'{package} {executable} --help did not exit within {HELP_TIMEOUT} s: its '
                    'main() must answer --help (e.g. argparse) before it starts ROS')
    assert result.returncode == 0, (
        f'{package} {executable} --help exited {result.returncode}:\n'
        f'{result.stdout}\n{result.stderr}')
    assert (result.stdout + result.stderr).strip(), f'{package} {executable} --help: no output'


def test_config_is_installed_into_the_share_dir():
    packages = pytest.importorskip('ament_index_python.packages')
    try:
        share = packages.get_package_share_directory('paduav_control')
    except packages.PackageNotFoundError:
        pytest.fail('paduav_control is not in the ament index: build and source the workspace')
    repo_config = os.path.join(WS, 'config')
    for root, _, files in os.walk(repo_config):
        for name in files:
            if not name.endswith(('.yaml', '.yml')):
                continue
            rel = os.path.relpath(os.path.join(root, name), repo_config)
            installed = os.path.join(share, 'config', rel)
            assert os.path.isfile(installed), f'config/{rel} is not installed (rebuild)'
            with open(os.path.join(root, name), 'rb') as a, open(installed, 'rb') as b:
                assert a.read() == b.read(), f'installed config/{rel} is stale (rebuild)'
