"""ros2 launch bip_ros handshake.launch.py [replay:=BAG] [rate:=1.0] [use_sim_time:=false]
[namespace:=NS]: the simulated graph of `bip-ros handshake` (sim_plant, pam_driver, smoother,
bip_node and sim_partner, or the replayer playing BAG instead of sim_partner).

Each node gets one params file (``bip_ros.ros.launch_params``): the shipped config merged
with the launch arguments under ``/**``, so the arguments win over ``config/<node>.yaml`` and
everything applies in any ``namespace``. sim_partner waits for bip_node to be active
(``wait_for_bip``) before its first reach and offers the hand again after each interaction
(``repeat_after_s``), so no interaction depends on start-up timing.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch_ros.actions import Node

from bip_ros.ros.launch_params import node_params_file

TRUE = ('1', 'true', 'yes', 'on')


def _nodes(context):
    cfg = os.path.join(get_package_share_directory('bip_ros'), 'config')
    arg = context.launch_configurations
    replay = arg.get('replay', '')
    namespace = arg.get('namespace', '').strip('/')
    common = {'use_sim_time': arg.get('use_sim_time', 'false').lower() in TRUE}

    def node(name, files=(), **overrides):
        # the replayer paces by the wall clock and publishes /clock: never use_sim_time
        base = {} if name == 'replayer' else common
        params = node_params_file(cfg, name, files, {**base, **overrides})
        return Node(package='bip_ros', executable=name, name=name, namespace=namespace,
                    output='screen', parameters=[str(params)])

    nodes = [node('sim_plant', ['plant']),
             node('pam_driver', autostart=True),           # lifecycle: configure + activate
             node('smoother'),
             node('bip_node', autostart=True)]             # lifecycle: configure + activate
    if replay:
        nodes.append(node('replayer', bag=replay, rate=float(arg.get('rate', '1.0'))))
    else:
        nodes.append(node('sim_partner', wait_for_bip=True,
                          repeat_after_s=float(arg.get('repeat_after_s', '3.0'))))
    return nodes


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('replay', default_value='',
                              description='bag to replay instead of sim_partner'),
        DeclareLaunchArgument('rate', default_value='1.0',
                              description='replay speed (!= 1: the replayer publishes /clock; '
                                          'set use_sim_time:=true)'),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='every node follows /clock'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of every node and topic, e.g. arm1'),
        DeclareLaunchArgument('repeat_after_s', default_value='3.0',
                              description='sim_partner offers the hand again this long after '
                                          'an interaction ends (< 0: once)'),
        OpaqueFunction(function=_nodes),
    ])
