"""Start the hand's graph: as rig B's, every node holding the five joints of the hand."""

import importlib.util
import os

from launch import LaunchDescription

NODES = ('recorder', 'identifier', 'controller', 'antagonistic_split', 'reference_generator',
         'plant')


def generate_launch_description() -> LaunchDescription:
    """Return the hand's graph, its parameters from config/hand.yaml."""
    here = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'single_wire.launch.py')
    spec = importlib.util.spec_from_file_location('single_wire_launch', here)
    single = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(single)
    return single.generate_launch_description('hand', NODES)
