"""The launch files describe the same graphs as graph.RIG_NODES (needs launch_ros)."""

import importlib.util
from pathlib import Path

import pytest

from sma_laguerre_control.nodes.graph import RIG_NODES

LAUNCH = Path(__file__).resolve().parents[1] / 'launch'


@pytest.mark.parametrize('rig', sorted(RIG_NODES))
@pytest.mark.parametrize('profile', ['robust', 'paper'])
def test_launch_file_starts_the_rig_graph(rig, profile, monkeypatch):
    pytest.importorskip('launch_ros', reason='launch_ros is not installed (no ROS here)')
    from launch import LaunchContext
    from launch.actions import OpaqueFunction
    from launch_ros.actions import Node
    import ament_index_python.packages as index
    monkeypatch.setattr(index, 'get_package_share_directory',
                        lambda package: str(LAUNCH.parent))
    spec = importlib.util.spec_from_file_location('launch_file', LAUNCH / f'{rig}.launch.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    context = LaunchContext()
    context.launch_configurations.update(time_mode='realtime', control_profile=profile)
    nodes = [action for entity in description.entities if isinstance(entity, OpaqueFunction)
             for action in entity.execute(context) if isinstance(action, Node)]
    assert len(nodes) == len(RIG_NODES[rig])
