"""Packaging consistency of the workspace: package.xml against the code, setup.py, setup.cfg.

Dependency rule, per ament_python package: every module that the package's Python files import
from outside the standard library and the package itself is declared in its ``package.xml``
(``depend``/``exec_depend`` for ``<pkg>/<pkg>/**`` and ``<pkg>/launch/``, also
``test_depend`` for ``<pkg>/test/**``), and every declared dependency is imported somewhere
(exec deps by the package code, test deps by the tests). Imports are read with :mod:`ast`
(also those inside functions and ``try``).

Import names map to rosdep keys through :data:`KEY_MODULES` (e.g. ``yaml`` ->
``python3-yaml``); a module not listed there is its own key (ROS packages: ``rclpy``,
``std_msgs``, ...). To add a dependency: declare the key in package.xml and, for a non-ROS
Python package, add its mapping here.
"""

import ast
import configparser
import os
import re
import sys
import xml.etree.ElementTree as ET

import pytest

WS = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SRC = os.path.join(WS, 'src')

# rosdep key -> top-level import names. pip-only packages use the `python3-<name>-pip` key
# convention of rosdep.
KEY_MODULES = {
    'python3-numpy': ('numpy',),
    'python3-scipy': ('scipy',),
    'python3-yaml': ('yaml',),
    'python3-matplotlib': ('matplotlib', 'mpl_toolkits'),
    'python3-pymavlink': ('pymavlink',),
    'python3-rosbags-pip': ('rosbags',),
    'python3-pytest': ('pytest', '_pytest'),
    'python3-hypothesis': ('hypothesis',),
    'python3-ruff-pip': ('ruff',),
    'python3-pandas': ('pandas',),
    'python3-tqdm': ('tqdm',),
    'python3-pyarrow-pip': ('pyarrow',),
    'python3-distributed': ('distributed', 'dask'),
}
MODULE_KEY = {m: key for key, modules in KEY_MODULES.items() for m in modules}

# Declared dependencies that are used without a Python import (run as a program, loaded as
# data...). package name -> {key: reason}.
NOT_IMPORTED = {}

# Imports allowed without a declaration, each with its reason (e.g. an optional, lazy import of
# a workspace package that depends on this one, which cannot be declared without a cycle).
# package name -> {module: reason}. Keep it empty where possible.
UNDECLARED_OK = {
    'paduav_sim': {'dask': 'optional: imported only by `campaign --scheduler` (a Dask '
                           'cluster); declared as a test dependency (python3-distributed)'},
}

DEP_TAGS_RUN = ('depend', 'exec_depend')
DEP_TAGS_TEST = ('test_depend',)


def python_packages():
    """Names of the ament_python packages under src/ (those with a setup.py)."""
    return sorted(
        name for name in os.listdir(SRC)
        if os.path.isfile(os.path.join(SRC, name, 'setup.py'))
        and os.path.isfile(os.path.join(SRC, name, 'package.xml')))


def all_packages():
    """Names of every package under src/ (those with a package.xml)."""
    return sorted(
        name for name in os.listdir(SRC)
        if os.path.isfile(os.path.join(SRC, name, 'package.xml')))


def imported_modules(source, filename='<string>'):
    """Return the top-level names of the absolute imports in Python ``source``."""
    tree = ast.parse(source, filename=filename)
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split('.')[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split('.')[0])
    return names


def python_files(top):
    """Every ``*.py`` file below ``top`` (following no symlinks)."""
    out = []
    for root, dirs, files in os.walk(top):
        dirs[:] = sorted(d for d in dirs if d not in ('__pycache__',) and not d.startswith('.'))
        out.extend(os.path.join(root, f) for f in sorted(files) if f.endswith('.py'))
    return out


def run_files(pkg_dir, name):
    """Python files whose imports are run dependencies: the package and its launch files."""
    files = python_files(os.path.join(pkg_dir, name))
    launch = os.path.join(pkg_dir, 'launch')
    if os.path.isdir(launch):
        files += python_files(launch)
    return files


def imports_of(paths):
    """Map top-level module -> first file importing it, over ``paths``."""
    found = {}
    for path in paths:
        with open(path, 'r', encoding='utf-8') as stream:
            for name in imported_modules(stream.read(), path):
                found.setdefault(name, path)
    return found


def local_modules(top):
    """Top-level module names that live in folder ``top`` itself (test helpers, conftest)."""
    names = set()
    if os.path.isdir(top):
        for entry in os.listdir(top):
            if entry.endswith('.py'):
                names.add(entry[:-3])
            elif os.path.isfile(os.path.join(top, entry, '__init__.py')):
                names.add(entry)
    return names


def declared(package_xml):
    """Return ``{tag: set(keys)}`` of the dependency tags of a package.xml."""
    root = ET.parse(package_xml).getroot()
    deps = {}
    for tag in DEP_TAGS_RUN + DEP_TAGS_TEST + ('build_depend', 'buildtool_depend'):
        deps[tag] = {el.text.strip() for el in root.findall(tag) if el.text}
    return deps


def key_of(module):
    """Rosdep key of an imported top-level module."""
    return MODULE_KEY.get(module, module)


def check_dependencies(name, run_imports, test_imports, deps, local=(), not_imported=None,
                       cyclic=()):
    """Return the list of problems of one package (empty when consistent).

    Parameters
    ----------
    name : str
        Package name (its own imports are local).
    run_imports, test_imports : dict
        Top-level module -> a file importing it, for the package code and for its tests.
    deps : dict
        ``{tag: set(keys)}`` as returned by :func:`declared`.
    local : iterable of str
        Further module names that are local (test helpers).
    not_imported : dict, optional
        Declared keys used without an import, with the reason.
    cyclic : iterable of str, optional
        Workspace packages that depend on ``name`` (importing them makes a cycle).
    """
    not_imported = not_imported or {}
    cyclic = set(cyclic)
    skip = set(sys.stdlib_module_names) | {name, '__future__'} | set(local)
    run_keys = set().union(*(deps.get(t, set()) for t in DEP_TAGS_RUN))
    test_keys = set().union(*(deps.get(t, set()) for t in DEP_TAGS_TEST))
    problems = []
    used_run, used_test = set(), set()
    for module, where in sorted(run_imports.items()):
        if module in skip:
            continue
        key = key_of(module)
        used_run.add(key)
        if key in cyclic:
            problems.append(f'{where}: imports {module!r}, which depends on {name}: a '
                            'dependency cycle colcon cannot order; move this code into '
                            f'{module} (or into a package depending on both)')
        elif key not in run_keys:
            problems.append(f'{where}: imports {module!r}; declare <exec_depend>{key}'
                            f'</exec_depend> in src/{name}/package.xml'
                            + ('' if module in MODULE_KEY or '_' in module else
                               ' (or map it to its rosdep key in test/test_packaging.py)'))
    for module, where in sorted(test_imports.items()):
        if module in skip:
            continue
        key = key_of(module)
        used_test.add(key)
        if key in cyclic:
            problems.append(f'{where}: imports {module!r}, which depends on {name}: a '
                            'dependency cycle colcon cannot order; move this test into '
                            f'{module}/test or the workspace test/ suites')
        elif key not in run_keys | test_keys:
            problems.append(f'{where}: imports {module!r}; declare <test_depend>{key}'
                            f'</test_depend> in src/{name}/package.xml')
    for key in sorted(run_keys - used_run - set(not_imported)):
        if key in used_test:
            problems.append(f'src/{name}/package.xml: {key} is used by the tests only; make it '
                            'a <test_depend>')
        else:
            problems.append(f'src/{name}/package.xml: {key} is declared but never imported')
    for key in sorted(test_keys - used_test - set(not_imported)):
        problems.append(f'src/{name}/package.xml: test_depend {key} is never imported by the '
                        'tests')
    return problems


@pytest.mark.parametrize('name', python_packages())
def test_dependencies_match_imports(name):
    pkg = os.path.join(SRC, name)
    run_imports = imports_of(run_files(pkg, name))
    test_dir = os.path.join(pkg, 'test')
    test_imports = imports_of(python_files(test_dir)) if os.path.isdir(test_dir) else {}
    allowed = UNDECLARED_OK.get(name, {})
    run_imports = {m: f for m, f in run_imports.items() if m not in allowed}
    test_imports = {m: f for m, f in test_imports.items() if m not in allowed}
    problems = check_dependencies(
        name, run_imports, test_imports, declared(os.path.join(pkg, 'package.xml')),
        local=local_modules(test_dir), not_imported=NOT_IMPORTED.get(name),
        cyclic=dependents_of(name))
    assert not problems, '\n'.join(problems)


def dependents_of(name):
    """Workspace packages that declare a run dependency on ``name``."""
    out = set()
    for other in all_packages():
        deps = declared(os.path.join(SRC, other, 'package.xml'))
        if other != name and name in set().union(*(deps[t] for t in DEP_TAGS_RUN)):
            out.add(other)
    return out


def test_checker_flags_undeclared_and_unused():
    run = {'numpy': 'a.py', 'rclpy': 'b.py', 'os': 'b.py', 'mypkg': 'c.py'}
    test = {'pytest': 't.py', 'hypothesis': 't.py', 'helper': 't.py'}
    deps = {'exec_depend': {'python3-numpy', 'python3-scipy', 'python3-pytest'},
            'test_depend': {'python3-flaky'}}
    problems = check_dependencies('mypkg', run, test, deps, local={'helper'})
    text = '\n'.join(problems)
    assert "imports 'rclpy'; declare <exec_depend>rclpy</exec_depend>" in text
    assert "imports 'hypothesis'; declare <test_depend>python3-hypothesis" in text
    assert 'python3-scipy is declared but never imported' in text
    assert 'python3-pytest is used by the tests only' in text
    assert 'test_depend python3-flaky is never imported' in text
    assert "imports 'numpy'" not in text
    assert len(problems) == 5, text


def test_checker_flags_dependency_cycle():
    problems = check_dependencies('a_pkg', {'b_pkg': 'x.py'}, {}, {'exec_depend': {'b_pkg'}},
                                  cyclic={'b_pkg'})
    assert len(problems) == 1 and 'dependency cycle' in problems[0], problems


def test_checker_accepts_consistent_package():
    run = {'numpy': 'a.py', 'yaml': 'a.py', 'std_msgs': 'n.py', 'json': 'a.py'}
    test = {'pytest': 't.py', 'numpy': 't.py'}
    deps = {'depend': {'std_msgs'}, 'exec_depend': {'python3-numpy', 'python3-yaml'},
            'test_depend': {'python3-pytest'}}
    assert check_dependencies('mypkg', run, test, deps) == []


def test_imports_are_read_with_ast_everywhere():
    source = (
        'import os.path\n'
        'from a.b import c\n'
        'from . import sibling\n'
        'def f():\n'
        '    import scipy.linalg\n'
        'try:\n'
        '    import rclpy\n'
        'except ImportError:\n'
        '    rclpy = None\n'
        's = "import notamodule"\n')
    assert imported_modules(source) == {'os', 'a', 'scipy', 'rclpy'}


@pytest.mark.parametrize('name', python_packages())
def test_setup_files_match_package_xml(name):
    pkg = os.path.join(SRC, name)
    root = ET.parse(os.path.join(pkg, 'package.xml')).getroot()
    assert root.findtext('name') == name
    assert root.find('export/build_type').text == 'ament_python'
    with open(os.path.join(pkg, 'setup.py'), 'r', encoding='utf-8') as stream:
        setup_py = stream.read()
    assert re.search(r"package_name = '%s'" % name, setup_py)
    version = re.search(r"version='([^']+)'", setup_py)
    assert version and version.group(1) == root.findtext('version'), 'version mismatch'
    assert os.path.isfile(os.path.join(pkg, 'resource', name)), 'ament index marker missing'
    cfg = configparser.ConfigParser()
    cfg.read(os.path.join(pkg, 'setup.cfg'))
    assert cfg.get('install', 'install_scripts') == f'$base/lib/{name}'
    assert cfg.get('develop', 'script_dir') == f'$base/lib/{name}'


@pytest.mark.parametrize('name', all_packages())
def test_package_xml_is_valid_for_catkin_pkg(name):
    catkin_pkg = pytest.importorskip('catkin_pkg.package')
    pkg = catkin_pkg.parse_package(os.path.join(SRC, name, 'package.xml'))
    pkg.validate()
    assert pkg.licenses == ['BSD-3-Clause']


def test_msg_dependencies_match_package_xml():
    pkg = os.path.join(SRC, 'paduav_msgs')
    used = set()
    for folder in ('msg', 'srv', 'action'):
        top = os.path.join(pkg, folder)
        if not os.path.isdir(top):
            continue
        for entry in sorted(os.listdir(top)):
            with open(os.path.join(top, entry), 'r', encoding='utf-8') as stream:
                for line in stream:
                    field = line.split('#', 1)[0].split()
                    if field and '/' in field[0]:
                        used.add(field[0].split('/')[0])
    deps = declared(os.path.join(pkg, 'package.xml'))
    assert used - {'paduav_msgs'} == deps['depend'], 'msg field packages vs <depend>'
    with open(os.path.join(pkg, 'CMakeLists.txt'), 'r', encoding='utf-8') as stream:
        cmake = stream.read()
    for dep in used:
        assert f'find_package({dep} REQUIRED)' in cmake
    listed = set(re.findall(r'"(msg/[A-Za-z0-9]+\.msg)"', cmake))
    present = {f'msg/{f}' for f in os.listdir(os.path.join(pkg, 'msg')) if f.endswith('.msg')}
    assert listed == present, 'every msg/*.msg is listed in rosidl_generate_interfaces'


def expected_dependencies(name):
    """Return ``(exec_keys, test_keys)`` that the imports of package ``name`` call for."""
    pkg = os.path.join(SRC, name)
    test_dir = os.path.join(pkg, 'test')
    skip = set(sys.stdlib_module_names) | {name, '__future__'} | local_modules(test_dir)
    skip |= set(UNDECLARED_OK.get(name, {}))
    run = {key_of(m) for m in imports_of(run_files(pkg, name)) if m not in skip}
    run -= dependents_of(name)
    test = set()
    if os.path.isdir(test_dir):
        test = {key_of(m) for m in imports_of(python_files(test_dir)) if m not in skip} - run
        test -= dependents_of(name)
    return sorted(run), sorted(test)


def write_dependencies(name):
    """Replace the exec_depend/test_depend lines of ``src/<name>/package.xml`` by the expected."""
    path = os.path.join(SRC, name, 'package.xml')
    with open(path, 'r', encoding='utf-8') as stream:
        lines = stream.read().splitlines()
    pattern = re.compile(r'\s*<(exec_depend|test_depend)>[^<]*</\1>\s*$')
    first = next(i for i, line in enumerate(lines) if pattern.match(line))
    kept = [line for line in lines if not pattern.match(line)]
    run, test = expected_dependencies(name)
    block = [f'  <exec_depend>{key}</exec_depend>' for key in run]
    block += [''] + [f'  <test_depend>{key}</test_depend>' for key in test]
    offset = sum(1 for line in lines[:first] if pattern.match(line))
    kept[first - offset:first - offset] = block
    text = re.sub(r'\n{3,}', '\n\n', '\n'.join(kept) + '\n')
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(text)


def main(argv=None):
    """Print (or, with ``--write``, set) the dependency lines each package.xml should hold.

    ``python test/test_packaging.py [--write]``; ``--write`` needs one existing exec_depend or
    test_depend line in each package.xml to place the block.
    """
    argv = sys.argv[1:] if argv is None else argv
    for name in python_packages():
        if '--write' in argv:
            write_dependencies(name)
        run, test = expected_dependencies(name)
        print(f'src/{name}/package.xml:')
        for key in run:
            print(f'  <exec_depend>{key}</exec_depend>')
        for key in test:
            print(f'  <test_depend>{key}</test_depend>')
    return 0


if __name__ == '__main__':
    sys.exit(main())
