"""The launch files describe the same graphs as graph.RIG_NODES (needs launch_ros)."""

import importlib.util
from pathlib import Path

import pytest

from sma_laguerre_control.graph import RIG_NODES

LAUNCH = Path(__file__).resolve().parents[1] / 'launch'


@pytest.mark.parametrize('rig', sorted(RIG_NODES))
def test_launch_file_starts_the_rig_graph(rig, monkeypatch):
    pytest.importorskip('launch_ros', reason='launch_ros is not installed (no ROS here)')
    from launch_ros.actions import Node
    import ament_index_python.packages as index
    monkeypatch.setattr(index, 'get_package_share_directory',
                        lambda package: str(LAUNCH.parent))
    spec = importlib.util.spec_from_file_location('launch_file', LAUNCH / f'{rig}.launch.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    nodes = [a for a in description.entities if isinstance(a, Node)]
    assert len(nodes) == len(RIG_NODES[rig])
