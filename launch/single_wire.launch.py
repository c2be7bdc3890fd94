"""Start rig A's graph: recorder, identifier, controller, reference_generator, plant."""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = 'sma_laguerre_control'
NODES = ('recorder', 'identifier', 'controller', 'reference_generator', 'plant')


def _nodes(context, rig, nodes):
    """Return the nodes, with config/paper.yaml after the rig's file for the paper profile."""
    config = os.path.join(get_package_share_directory(PACKAGE), 'config')
    files = [os.path.join(config, f'{rig}.yaml')]
    if LaunchConfiguration('control_profile').perform(context) == 'paper':
        files.append(os.path.join(config, 'paper.yaml'))
    time_mode = LaunchConfiguration('time_mode')
    actions = []
    for name in nodes:
        overrides = {} if name == 'recorder' else {'time_mode': time_mode}
        actions.append(Node(package=PACKAGE, executable=name, name=name, output='screen',
                            parameters=[*files, overrides]))
    return actions


def generate_launch_description(rig: str = 'single_wire', nodes=NODES) -> LaunchDescription:
    """Return the graph of one rig, its parameters from config/<rig>.yaml."""
    return LaunchDescription([
        DeclareLaunchArgument('time_mode', default_value='realtime',
                              description='realtime or lockstep'),
        DeclareLaunchArgument('control_profile', default_value='robust',
                              description='robust, or paper (adds config/paper.yaml)'),
        OpaqueFunction(function=_nodes, args=[rig, nodes]),
    ])
