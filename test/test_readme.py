"""The README documents every executable, node parameter and topic (docs stay in step)."""

import importlib
from pathlib import Path

import pytest

from test_packaging import console_scripts

README = (Path(__file__).resolve().parents[1] / 'README.md').read_text()
NODES = ('plant', 'identifier', 'controller', 'antagonistic_split', 'reference_generator',
         'recorder')


def test_every_executable_is_documented():
    for name in console_scripts():
        assert f'| `{name}` |' in README, name


@pytest.mark.parametrize('node', NODES)
def test_every_parameter_is_documented(node):
    pytest.importorskip('rclpy')
    module = importlib.import_module(f'sma_laguerre_control.nodes.{node}')
    for param in module.PARAMS:
        assert f'| `{param.name}` |' in README, f'{node}: {param.name}'


def test_every_topic_of_the_contract_is_documented():
    for topic in ('reference', 'joint_states', 'voltage_command', 'voltage_left',
                  'voltage_right', 'laguerre_weights', '/diagnostics', '/clock'):
        assert f'`{topic}`' in README, topic
    assert '`~/reset`' in README
