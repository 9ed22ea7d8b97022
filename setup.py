"""ament_python package definition for bip_ros (works with colcon and with plain pip)."""
import os
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'bip_ros'
NODES = [
    'tracker_bridge',
    'sim_partner',
    'bip_node',
    'smoother',
    'pam_driver',
    'sim_plant',
    'recorder',
    'replayer',
    'trajectory_player',
]


def tree(src, dst_root):
    """data_files entries mirroring every file below ``src`` under ``share/bip_ros/dst_root``."""
    entries = {}
    for path in glob(os.path.join(src, '**', '*'), recursive=True):
        if os.path.isfile(path):
            rel_dir = os.path.relpath(os.path.dirname(path), src)
            dst = os.path.normpath(os.path.join('share', PACKAGE, dst_root, rel_dir))
            entries.setdefault(dst, []).append(path)
    return sorted(entries.items())


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=[PACKAGE, PACKAGE + '.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        *tree('config', 'config'),
        *tree('launch_scripts', 'launch'),
        *tree('bags', 'bags'),
        *tree('models', 'models'),
    ],
    install_requires=['setuptools', 'numpy', 'scipy', 'pyyaml', 'rosbags', 'mcap',
                      'mcap-ros2-support', 'matplotlib', 'tqdm'],
    zip_safe=False,
    maintainer='bip_ros developers',
    maintainer_email='bip_ros@example.com',
    description='Bayesian Interaction Primitives for a pneumatic musculoskeletal robot, on ROS 2.',
    license='Apache-2.0',
    python_requires='>=3.10',
    entry_points={
        'console_scripts': [
            'bip-ros = bip_ros.cli:main',
            *[f'{node} = {PACKAGE}.ros.nodes.{node}:main' for node in NODES],
        ],
    },
)
