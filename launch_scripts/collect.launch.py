"""ros2 launch bip_ros collect.launch.py [backend:=sim|internal|hardware] [valve_io_class:=...]
[partner:=sim|tracker] [library:=FILE] [out_dir:=DIR] [participant_index:=N] [namespace:=NS]:
the demonstration-collection graph (issue 12): pam_driver (sim_plant with backend sim),
trajectory_player, sim_partner in follow mode or tracker_bridge, and the recorder.

No bip_node or smoother: the player is the only publisher on /pam/reference (a second one
latches the driver's e-stop). The node list and its parameters are
``bip_ros.graph.collection.collection_nodes`` (the one home, also used by the launcher); each
node gets one params file (``bip_ros.ros.launch_params``): the shipped config merged with
these, so they win over ``config/<node>.yaml`` in any namespace. ``bip-ros collect`` drives a
session against it (play, record, check).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch_ros.actions import Node

from bip_ros.graph.collection import CollectionOptions, collection_nodes
from bip_ros.ros.launch_params import node_params_file

ARGS = {
    'backend': ('sim', 'pam_driver backend: sim (sim_plant) | internal | hardware (valves)'),
    'valve_io_class': ('', "backend hardware: the valve driver, 'package.module:Class'"),
    'partner': ('sim', 'sim (sim_partner, follow mode) | tracker (tracker_bridge)'),
    'library': ('', "trajectory library (YAML); '': the shipped example (the simulator's 12)"),
    'out_dir': ('recordings', 'recorder output folder'),
    'participant_index': ('0', 'sim_partner: which seeded participant'),
    'namespace': ('', 'namespace of every node and topic'),
}


def _nodes(context):
    cfg = os.path.join(get_package_share_directory('bip_ros'), 'config')
    arg = {k: context.launch_configurations.get(k, v[0]) for k, v in ARGS.items()}
    opts = CollectionOptions(backend=arg['backend'], valve_io_class=arg['valve_io_class'],
                             partner=arg['partner'], library=arg['library'],
                             out_dir=arg['out_dir'],
                             participant_index=int(arg['participant_index']))
    namespace = arg['namespace'].strip('/')
    nodes = []
    for name, files, overrides in collection_nodes(opts):
        params = node_params_file(cfg, name, files, overrides)
        nodes.append(Node(package='bip_ros', executable=name, name=name, namespace=namespace,
                          output='screen', parameters=[str(params)]))
    return nodes


def generate_launch_description():
    return LaunchDescription([
        *(DeclareLaunchArgument(k, default_value=v[0], description=v[1])
          for k, v in ARGS.items()),
        OpaqueFunction(function=_nodes),
    ])
