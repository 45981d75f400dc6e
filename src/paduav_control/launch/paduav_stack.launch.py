"""Launch the PADUAV node stack on a ROS 2 installation with ``ros2 launch`` (Jazzy).

    ros2 launch paduav_control paduav_stack.launch.py scenario:=case1 controller:=baseline \
        seed:=3 duration:=25.0 out_dir:=/tmp/case1 mode:=lockstep

Starts the same graph as the ``stack`` runner (one process per node, every node on sim time,
the stack YAML as parameter file): plant_simulator (paduav_sim), reference,
position_controller, flatness_allocation, attitude_controller (attitude tracking and thrust
allocation) and joint_tracker for subplanes 1 and 2. The launch shuts down when the plant ends
its run. On machines without ``launch`` (the PyPI wheels) use ``stack`` instead.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

# (executable, node name, package, extra parameters)
NODES = (
    ('reference', 'reference', 'paduav_control', {}),
    ('position_controller', 'position_controller', 'paduav_control', {}),
    ('flatness_allocation', 'flatness_allocation', 'paduav_control', {}),
    ('attitude_controller', 'attitude_controller', 'paduav_control', {}),
    ('joint_tracker', 'joint_tracker1', 'paduav_control', {'subplane': 1}),
    ('joint_tracker', 'joint_tracker2', 'paduav_control', {'subplane': 2}),
)


def generate_launch_description():
    """Launch description of the whole stack (see the module docstring)."""
    share = get_package_share_directory('paduav_control')
    args = [
        DeclareLaunchArgument('config', default_value=os.path.join(share, 'config',
                                                                   'paduav.yaml'),
                              description='stack parameter YAML'),
        DeclareLaunchArgument('scenario', default_value='case1',
                              description='scenario name in config/scenarios or a path'),
        DeclareLaunchArgument('controller', default_value='singularity_free',
                              description='singularity_free or baseline'),
        DeclareLaunchArgument('seed', default_value='0', description='noise seed'),
        DeclareLaunchArgument('duration', default_value='-1.0',
                              description="simulated time [s]; < 0: the scenario's"),
        DeclareLaunchArgument('out_dir', default_value='',
                              description='trajectory.csv, summary.json and plots here'),
        DeclareLaunchArgument('mode', default_value='lockstep',
                              description='lockstep or realtime'),
    ]
    config = LaunchConfiguration('config')
    common = {'use_sim_time': True,
              'nodes.controller': LaunchConfiguration('controller')}
    plant = Node(
        package='paduav_sim', executable='plant_simulator', name='plant', output='screen',
        parameters=[config, common, {
            'nodes.plant.scenario': LaunchConfiguration('scenario'),
            'nodes.plant.seed': ParameterValue(LaunchConfiguration('seed'), value_type=int),
            'nodes.plant.duration': ParameterValue(LaunchConfiguration('duration'),
                                                   value_type=float),
            'nodes.plant.out_dir': LaunchConfiguration('out_dir'),
            'nodes.plant.mode': LaunchConfiguration('mode'),
        }])
    nodes = [plant]
    for executable, name, package, extra in NODES:
        params = [config, common, extra]
        if name == 'reference':
            params.append({'reference.scenario': LaunchConfiguration('scenario')})
        nodes.append(Node(package=package, executable=executable, name=name, output='screen',
                          parameters=params))
    stop = RegisterEventHandler(OnProcessExit(target_action=plant,
                                              on_exit=[EmitEvent(event=Shutdown(
                                                  reason='plant finished its run'))]))
    return LaunchDescription(args + nodes + [stop])
