"""Start rig B's graph: as rig A's, with the antagonistic_split between controller and plant."""

import importlib.util
import os

from launch import LaunchDescription

NODES = ('recorder', 'identifier', 'controller', 'antagonistic_split', 'reference_generator',
         'plant')


def generate_launch_description() -> LaunchDescription:
    """Return rig B's graph, its parameters from config/antagonistic.yaml."""
    here = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'single_wire.launch.py')
    spec = importlib.util.spec_from_file_location('single_wire_launch', here)
    single = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(single)
    return single.generate_launch_description('antagonistic', NODES)
