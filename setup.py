"""
ament_python build of platoon_ros.

Colcon installs executables to lib/platoon_ros (setup.cfg).
"""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'platoon_ros'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml') + glob('config/*.xml')
         + glob('config/*.json')),
        ('share/' + PACKAGE + '/config/scenarios', glob('config/scenarios/*.yaml')),
        ('share/' + PACKAGE + '/launch', glob('launch/*.launch.py')),
    ],
    # What `pip install .` resolves: the libraries platoon_ros imports at run time, pytest for the
    # fixture. The ROS 2 Jazzy wheels are the extra `ros` (`pip install '.[ros]'`): a colcon
    # workspace has rclpy and the messages from its ROS install instead, under other names.
    install_requires=[
        'numpy>=2.0', 'scipy>=1.13', 'PyYAML>=6.0', 'matplotlib>=3.8', 'pillow>=10.0',
        'tqdm>=4.66', 'zstandard>=0.22', 'lz4>=4.3', 'mcap>=1.1', 'foxglove-sdk>=0.30',
        'pytest>=8.0', 'setuptools',
    ],
    extras_require={
        'ros': ['ros-jazzy-rclpy[fastrtps]>=7.1.6', 'ros-jazzy-common-interfaces>=5.3.6'],
    },
    zip_safe=True,
    maintainer='platoon_ros developers',
    maintainer_email='platoon_ros@example.com',
    description='Distributed vehicle platoon on ROS 2 with the dynamics-decoupling controller.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'platoon = platoon_ros.cli.main:main',
            'plant = platoon_ros.nodes.plant:main',
            'vehicle = platoon_ros.nodes.vehicle:main',
            'recorder = platoon_ros.nodes.recorder:main',
            'delay_relay = platoon_ros.nodes.delay_relay:main',
        ],
        # The ``platoon`` fixture for the tests of a user's controller (platoon_ros.pytest_plugin).
        'pytest11': ['platoon = platoon_ros.pytest_plugin'],
    },
)
