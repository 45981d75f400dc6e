"""The ``ros2 launch`` file declares the whole stack; where ``launch`` exists it is loaded.

``launch`` / ``launch_ros`` are not on PyPI, so here the file is checked statically (it
compiles; it declares every node of the stack with an executable that exists as an entry
point module); on a ROS installation it is also imported and its description generated.
"""

import ast
import importlib.util
import os

import pytest

WS = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LAUNCH = os.path.join(WS, 'src', 'paduav_control', 'launch', 'paduav_stack.launch.py')
EXPECTED = {('paduav_sim', 'plant_simulator', 'plant'),
            ('paduav_control', 'reference', 'reference'),
            ('paduav_control', 'position_controller', 'position_controller'),
            ('paduav_control', 'flatness_allocation', 'flatness_allocation'),
            ('paduav_control', 'attitude_controller', 'attitude_controller'),
            ('paduav_control', 'joint_tracker', 'joint_tracker1'),
            ('paduav_control', 'joint_tracker', 'joint_tracker2')}
MODULES = {'plant_simulator': 'paduav_sim.plant_node',
           'reference': 'paduav_control.nodes.reference',
           'position_controller': 'paduav_control.nodes.position_controller',
           'flatness_allocation': 'paduav_control.nodes.flatness_allocation',
           'attitude_controller': 'paduav_control.nodes.attitude_controller',
           'joint_tracker': 'paduav_control.nodes.joint_tracker'}


def _source():
    with open(LAUNCH, 'r', encoding='utf-8') as stream:
        return stream.read()


def _declared_nodes(tree):
    """(package, executable, name) of the Node(...) calls and of the NODES table."""
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, 'id', None) == 'Node':
            kw = {k.arg: k.value for k in node.keywords}
            if all(isinstance(kw.get(k), ast.Constant) for k in ('package', 'executable',
                                                                  'name')):
                found.add(tuple(kw[k].value for k in ('package', 'executable', 'name')))
        if isinstance(node, ast.Assign) and any(getattr(t, 'id', None) == 'NODES'
                                                for t in node.targets):
            for executable, name, package, _ in ast.literal_eval(node.value):
                found.add((package, executable, name))
    return found


def test_launch_file_compiles_and_declares_every_node():
    source = _source()
    compile(source, LAUNCH, 'exec')
    tree = ast.parse(source, LAUNCH)
    functions = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert 'generate_launch_description' in functions
    assert _declared_nodes(tree) == EXPECTED
    for arg in ('scenario', 'controller', 'seed', 'duration', 'out_dir', 'mode', 'config'):
        assert f"'{arg}'" in source
    # every executable it starts has its module (the entry point target) in the sources
    for module in MODULES.values():
        pkg = module.split('.')[0]
        path = os.path.join(WS, 'src', pkg, *module.split('.')) + '.py'
        assert os.path.isfile(path), path


def test_launch_file_loads_where_launch_is_installed():
    if importlib.util.find_spec('launch') is None or \
            importlib.util.find_spec('launch_ros') is None:
        pytest.skip('launch / launch_ros not installed (not on PyPI); checked statically above')
    from launch_ros.actions import Node
    spec = importlib.util.spec_from_file_location('paduav_stack_launch', LAUNCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    nodes = [e for e in description.entities if isinstance(e, Node)]
    assert len(nodes) == len(EXPECTED)
