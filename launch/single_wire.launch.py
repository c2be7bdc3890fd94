"""Start rig A's graph: recorder, identifier, controller, reference_generator, plant."""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = 'sma_laguerre_control'
NODES = ('recorder', 'identifier', 'controller', 'reference_generator', 'plant')


def generate_launch_description(rig: str = 'single_wire', nodes=NODES) -> LaunchDescription:
    """Return the graph of one rig, its parameters from config/<rig>.yaml."""
    params = os.path.join(get_package_share_directory(PACKAGE), 'config', f'{rig}.yaml')
    time_mode = LaunchConfiguration('time_mode')
    actions = [DeclareLaunchArgument('time_mode', default_value='realtime',
                                     description='realtime or lockstep')]
    for name in nodes:
        overrides = {'time_mode': time_mode}
        if name == 'recorder':
            overrides = {}
        actions.append(Node(package=PACKAGE, executable=name, name=name, output='screen',
                            parameters=[params, overrides]))
    return LaunchDescription(actions)
