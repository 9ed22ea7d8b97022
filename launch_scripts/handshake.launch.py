"""ros2 launch bip_ros handshake.launch.py [replay:=BAG]: the graph of `bip-ros handshake`."""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node


def generate_launch_description():
    cfg = os.path.join(get_package_share_directory('bip_ros'), 'config')
    muscles = os.path.join(cfg, 'muscles.yaml')
    replay = LaunchConfiguration('replay')
    use_replay = PythonExpression(["'", replay, "' != ''"])

    def node(name, extra=(), **kw):
        files = [muscles, *[os.path.join(cfg, f'{e}.yaml') for e in extra],
                 os.path.join(cfg, f'{name}.yaml')]
        return Node(package='bip_ros', executable=name, name=name, output='screen',
                    parameters=[f for f in files if os.path.isfile(f)] + kw.pop('params', []),
                    **kw)

    return LaunchDescription([
        DeclareLaunchArgument('replay', default_value='', description='bag to replay'),
        node('sim_plant', ['plant']),
        node('pam_driver', params=[{'autostart': True}]),     # lifecycle: configure + activate
        node('smoother'),
        node('bip_node', params=[{'autostart': True}]),       # lifecycle: configure + activate
        node('sim_partner', ['sim_partner'], condition=UnlessCondition(use_replay)),
        node('replayer', params=[{'bag': replay}], condition=IfCondition(use_replay)),
    ])
