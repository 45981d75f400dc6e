"""ament_python build of paduav_sim (plant model, scenario runner, plant node)."""

from setuptools import Extension, find_packages, setup

package_name = 'paduav_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/urdf', ['urdf/paduav.urdf']),
    ],
    # The compiled physics kernel (same arithmetic as dynamics.py/integrator.py, bit for bit:
    # IEEE doubles, no FMA contraction, no fast-math). A C compiler is needed anyway for
    # paduav_msgs; sim.physics_backend: python runs without it.
    ext_modules=[Extension('paduav_sim._physics', sources=['paduav_sim/_physics.c'],
                           extra_compile_args=['-O2', '-ffp-contract=off', '-fno-fast-math',
                                               '-std=c99'])],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='PADUAV maintainers',
    maintainer_email='paduav-maintainers@example.org',
    description='PADUAV plant simulator: multibody dynamics, sensors, scenarios, plant node.',
    license='BSD-3-Clause',
    tests_require=['pytest'],
    entry_points={
        # One line per executable: '<executable> = <module>:main'. It is installed as
        # lib/paduav_sim/<executable>, where `ros2 run paduav_sim <executable>` finds it.
        'console_scripts': [
            'scenario = paduav_sim.scenario:main',
            'campaign = paduav_sim.campaign:main',
            'plant_simulator = paduav_sim.plant_node:main',
        ],
    },
)
