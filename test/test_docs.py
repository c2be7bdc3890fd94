"""The README documents every executable, node parameter and topic (docs stay in step)."""

import importlib
from pathlib import Path

import pytest

from test_packaging import console_script, executables

README = (Path(__file__).resolve().parents[1] / 'README.md').read_text()
NODES = ('plant', 'identifier', 'controller', 'antagonistic_split', 'reference_generator',
         'recorder')


def test_every_executable_is_documented():
    for name in executables():
        assert f'| `{name}` | `{console_script(name)}` |' in README, name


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


def test_the_parameter_tables_are_the_generated_ones():
    """The README's tables are what the declarations give (defaults of both profiles)."""
    pytest.importorskip('rclpy')
    from sma_laguerre_control.nodes.settings import readme_tables
    for group, table in readme_tables().items():
        assert table in README, f'{group}: regenerate with nodes.settings.readme_tables()'
