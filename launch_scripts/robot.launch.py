"""ros2 launch bip_ros robot.launch.py valve_io_class:=pkg.module:Class [tracker:=udp] ...

The graph on the real robot PC: tracker_bridge (hand tracker -> /human/right_hand), bip_node,
smoother, pam_driver on the hardware backend, and optionally the recorder. No simulated node
(handshake.launch.py is the simulated graph). Refuses to start unless ROS_DOMAIN_ID is set:
a robot must not join whatever graph shares the default domain 0.

Arguments (``ros2 launch bip_ros robot.launch.py --show-args``): tracker, tracker_topic,
tracker_frame, frame_id, model, backend, valve_io_class, record, record_dir, params_file.
Parameter values given here are written to a node-specific parameter file placed after the
shipped ``config/<node>.yaml``, so they win over it (a ``/**`` override would not).
"""
import os
import tempfile

import yaml
from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

ARGS = {
    'tracker': ('udp', 'tracker_bridge input: point | pose | markers | udp'),
    'tracker_topic': ('', 'tracker input topic (empty: the input\'s default)'),
    'tracker_frame': ('', 'sensor frame the tracker publishes in (empty: any)'),
    'frame_id': ('base_link', 'robot frame of /human/right_hand'),
    'model': ('', 'BIP model file (npz); empty: the bundled model'),
    'backend': ('hardware', 'pam_driver backend: hardware (the valves); internal only for a '
                            'bench test without valves'),
    'valve_io_class': ('', "the valve driver, 'package.module:Class' (a "
                           'bip_ros.control.valve_io.ValveIO)'),
    'record': ('false', 'also start the recorder (true | false)'),
    'record_dir': ('recordings', 'recorder output folder'),
    'params_file': ('', 'a parameter file of your own, applied last (e.g. the tracker '
                        'transform of this robot)'),
}


def _require_domain() -> None:
    if not os.environ.get('ROS_DOMAIN_ID', '').strip():
        raise RuntimeError('robot.launch.py: set ROS_DOMAIN_ID (e.g. export ROS_DOMAIN_ID=42; '
                           'the same on the tracker PC) - refusing to start on the default '
                           'domain')


def _nodes(context):
    arg = {name: LaunchConfiguration(name).perform(context) for name in ARGS}
    cfg = os.path.join(get_package_share_directory('bip_ros'), 'config')
    overrides = {
        'tracker_bridge': {'input': arg['tracker'], 'input_topic': arg['tracker_topic'],
                           'input_frame_id': arg['tracker_frame'], 'frame_id': arg['frame_id']},
        'bip_node': {'model_path': arg['model'], 'frame_id': arg['frame_id'],
                     'autostart': True},
        'smoother': {},
        'pam_driver': {'backend': arg['backend'], 'valve_io_class': arg['valve_io_class'],
                       'autostart': True},
        'recorder': {'out_dir': arg['record_dir']},
    }
    with tempfile.NamedTemporaryFile('w', prefix='bip_ros_robot_', suffix='.yaml',
                                     delete=False) as fh:
        yaml.safe_dump({name: {'ros__parameters': values}
                        for name, values in overrides.items() if values}, fh)
        launch_params = fh.name
    record = arg['record'].strip().lower() in ('true', '1', 'yes')
    nodes = []
    for name in overrides:
        if name == 'recorder' and not record:
            continue
        files = [os.path.join(cfg, 'muscles.yaml'), os.path.join(cfg, f'{name}.yaml'),
                 launch_params]
        if arg['params_file']:
            files.append(arg['params_file'])
        nodes.append(Node(package='bip_ros', executable=name, name=name, output='screen',
                          parameters=[f for f in files if os.path.isfile(f)]))
    return nodes


def generate_launch_description():
    _require_domain()
    return LaunchDescription([
        *[DeclareLaunchArgument(name, default_value=default, description=text)
          for name, (default, text) in ARGS.items()],
        OpaqueFunction(function=_nodes),
    ])
