"""Package metadata: package.xml format 3, ament_python, dependencies, script dirs."""

import ast
import configparser
from pathlib import Path
import xml.etree.ElementTree as ElementTree

ROOT = Path(__file__).resolve().parents[1]


def console_scripts():
    """Return the CONSOLE_SCRIPTS list of setup.py as {name: target}."""
    tree = ast.parse((ROOT / 'setup.py').read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and node.targets[0].id == 'CONSOLE_SCRIPTS':
            entries = ast.literal_eval(node.value)
            return dict(tuple(part.strip() for part in e.split('=')) for e in entries)
    raise AssertionError('setup.py has no CONSOLE_SCRIPTS list')


def test_package_xml():
    root = ElementTree.parse(ROOT / 'package.xml').getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == 'sma_laguerre_control'
    assert root.findtext('license') == 'Apache-2.0'
    assert root.find('export/build_type').text == 'ament_python'
    exec_depends = {e.text for e in root.findall('exec_depend')}
    assert {'rclpy', 'std_msgs', 'sensor_msgs', 'diagnostic_msgs', 'std_srvs',
            'python3-numpy'} <= exec_depends
    test_depends = {e.text for e in root.findall('test_depend')}
    assert {'ament_flake8', 'ament_pep257', 'python3-pytest'} <= test_depends


def test_setup_cfg_puts_scripts_where_ros2_run_looks():
    config = configparser.ConfigParser()
    config.read(ROOT / 'setup.cfg')
    assert config['develop']['script_dir'] == '$base/lib/sma_laguerre_control'
    assert config['install']['install_scripts'] == '$base/lib/sma_laguerre_control'


def test_layout():
    for path in ('resource/sma_laguerre_control', 'LICENSE', 'README.md', '.gitignore',
                 'requirements.txt', 'Makefile', '.ci/run', 'sim', 'config', 'test'):
        assert (ROOT / path).exists(), path
    assert not (ROOT / 'sim' / '__init__.py').exists()  # data, not a Python package


def test_console_scripts_point_at_main_functions():
    import importlib
    for name, target in console_scripts().items():
        module, function = target.split(':')
        assert callable(getattr(importlib.import_module(module), function)), name
