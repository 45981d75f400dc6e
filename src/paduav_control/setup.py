"""ament_python build of paduav_control (control core, ROS 2 nodes, MAVLink bridge)."""

import glob
import os

from setuptools import find_packages, setup

package_name = 'paduav_control'


def config_data_files():
    """Install ``config/`` (YAML, RViz and Foxglove layouts) into ``share/<pkg>/config``.

    Sub-folders are kept. ``config`` is a symlink to the repository's ``config/`` folder, so
    the single copy of the parameter files is installed where
    ``core.params.default_config_path`` looks for it through the ament index.
    """
    entries = []
    for root, dirs, files in os.walk('config', followlinks=True):
        dirs.sort()
        yamls = sorted(os.path.join(root, f) for f in files
                       if f.endswith(('.yaml', '.yml', '.rviz', '.json')))
        if yamls:
            entries.append((os.path.join('share', package_name, root), yamls))
    return entries


def launch_data_files():
    """Install ``launch/*.launch.py`` into ``share/<pkg>/launch`` (for ``ros2 launch``)."""
    files = sorted(glob.glob(os.path.join('launch', '*.launch.py')))
    return [(os.path.join('share', package_name, 'launch'), files)] if files else []


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ] + config_data_files() + launch_data_files(),
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='PADUAV maintainers',
    maintainer_email='paduav-maintainers@example.org',
    description='Singularity-free control of a PADUAV: control core, ROS 2 nodes, MAVLink bridge.',
    license='BSD-3-Clause',
    tests_require=['pytest'],
    entry_points={
        # One line per executable: '<executable> = <module>:main'. It is installed as
        # lib/paduav_control/<executable>, where `ros2 run paduav_control <executable>` finds it.
        'console_scripts': [
            'reference = paduav_control.nodes.reference:main',
            'position_controller = paduav_control.nodes.position_controller:main',
            'flatness_allocation = paduav_control.nodes.flatness_allocation:main',
            'attitude_controller = paduav_control.nodes.attitude_controller:main',
            'joint_tracker = paduav_control.nodes.joint_tracker:main',
            'stack = paduav_control.nodes.stack:main',
            'mavlink_bridge = paduav_control.nodes.mavlink_bridge:main',
            'mavlink_odometry = paduav_control.nodes.mavlink_odometry:main',
        ],
    },
)
