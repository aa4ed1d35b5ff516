"""ament_python build of platoon_cacc: ``ros2 run platoon_cacc cacc``."""
from setuptools import setup

PACKAGE = 'platoon_cacc'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=[PACKAGE],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='platoon_ros developers',
    maintainer_email='platoon_ros@example.com',
    description='A constant-time-headway CACC as an external platoon_ros vehicle node.',
    license='Apache-2.0',
    entry_points={'console_scripts': ['cacc = platoon_cacc.cacc_node:main']},
)
