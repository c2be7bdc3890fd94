"""
The launch files describe the same graphs as graph.RIG_NODES.

ROS 2's launch and launch_ros are not on the Python index, so here the launch files run
against a stand-in of the small part of their API they use (``LaunchDescription``,
``DeclareLaunchArgument``, ``OpaqueFunction``, ``LaunchConfiguration``, ``launch_ros``'s
``Node``): what is tested is the launch files' own logic (which executables, in which order,
which parameter files, which overrides), not ros2 launch itself. Where launch_ros is installed
(a ROS machine), the same checks run against the real one.
"""

import importlib.util
from pathlib import Path
import sys
import types

from helpers import executables
import pytest
from sma_laguerre_control.nodes.graph import RIG_NODES

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / 'launch'


def _stand_in() -> dict[str, types.ModuleType]:
    """Return modules that stand in for launch, launch.actions, ... and launch_ros.actions."""
    class LaunchDescription:
        def __init__(self, entities):
            self.entities = list(entities)

    class DeclareLaunchArgument:
        def __init__(self, name, default_value=None, description=''):
            self.name, self.default_value, self.description = name, default_value, description

    class OpaqueFunction:
        def __init__(self, function, args=()):
            self.function, self.args = function, list(args)

        def execute(self, context):
            return self.function(context, *self.args)

    class LaunchConfiguration:
        def __init__(self, name):
            self.name = name

        def perform(self, context):
            return context.launch_configurations[self.name]

    class LaunchContext:
        def __init__(self):
            self.launch_configurations = {}

    class Node:
        def __init__(self, **kwargs):
            self.kwargs = kwargs

    launch = types.ModuleType('launch')
    launch.LaunchDescription, launch.LaunchContext = LaunchDescription, LaunchContext
    actions = types.ModuleType('launch.actions')
    actions.DeclareLaunchArgument, actions.OpaqueFunction = DeclareLaunchArgument, OpaqueFunction
    substitutions = types.ModuleType('launch.substitutions')
    substitutions.LaunchConfiguration = LaunchConfiguration
    launch_ros = types.ModuleType('launch_ros')
    ros_actions = types.ModuleType('launch_ros.actions')
    ros_actions.Node = Node
    return {'launch': launch, 'launch.actions': actions, 'launch.substitutions': substitutions,
            'launch_ros': launch_ros, 'launch_ros.actions': ros_actions}


@pytest.fixture(params=['stand-in', 'launch_ros'])
def launch_api(request, monkeypatch):
    """Yield (LaunchContext, OpaqueFunction, Node) of the stand-in or of the real launch."""
    if request.param == 'launch_ros':
        pytest.importorskip('launch_ros', reason='launch_ros is not installed (no ROS here)')
    else:
        for name, module in _stand_in().items():
            monkeypatch.setitem(sys.modules, name, module)
    from launch import LaunchContext
    from launch.actions import OpaqueFunction
    from launch_ros.actions import Node
    import ament_index_python.packages as index
    monkeypatch.setattr(index, 'get_package_share_directory', lambda package: str(ROOT))
    return LaunchContext, OpaqueFunction, Node


def _node_fields(node):
    """Return (executable, name, parameters) of a launch_ros Node, real or stand-in."""
    if hasattr(node, 'kwargs'):
        return node.kwargs['executable'], node.kwargs['name'], node.kwargs['parameters']
    return node.node_executable, node.node_name, node._Node__parameters


@pytest.mark.parametrize('rig', sorted(RIG_NODES))
@pytest.mark.parametrize('profile', ['robust', 'paper'])
def test_launch_file_starts_the_rig_graph(rig, profile, launch_api):
    LaunchContext, OpaqueFunction, Node = launch_api
    spec = importlib.util.spec_from_file_location('launch_file', LAUNCH / f'{rig}.launch.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    context = LaunchContext()
    context.launch_configurations.update(time_mode='lockstep', control_profile=profile)
    nodes = [action for entity in description.entities if isinstance(entity, OpaqueFunction)
             for action in entity.execute(context) if isinstance(action, Node)]
    fields = [_node_fields(node) for node in nodes]
    assert [executable for executable, _, _ in fields] == list(RIG_NODES[rig])
    files = [str(ROOT / 'config' / f'{rig}.yaml')]
    if profile == 'paper':
        files.append(str(ROOT / 'config' / 'paper.yaml'))
    for executable, name, parameters in fields:
        assert executable in executables(), executable  # what ros2 run finds
        assert name == executable
        assert parameters[:len(files)] == files
        assert all(Path(f).is_file() for f in files)
        overrides = parameters[len(files):]
        if executable == 'recorder':
            assert overrides == [{}]
        else:  # the launch argument, as a substitution the real launch resolves later
            assert len(overrides) == 1 and set(overrides[0]) == {'time_mode'}
