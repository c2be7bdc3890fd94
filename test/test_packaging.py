"""Package metadata: package.xml format 3, ament_python, dependencies, script dirs."""

import ast
import configparser
from pathlib import Path
import xml.etree.ElementTree as ElementTree

from helpers import console_script, executables

ROOT = Path(__file__).resolve().parents[1]


def console_scripts():
    """Return the console scripts setup.py declares, as {name: target}."""
    namespace = {}
    tree = ast.parse((ROOT / 'setup.py').read_text())
    wanted = [node for node in tree.body if isinstance(node, ast.Assign)
              and node.targets[0].id in ('EXECUTABLES', 'CONSOLE_SCRIPTS')]
    exec(compile(ast.Module(body=wanted, type_ignores=[]), 'setup.py', 'exec'), namespace)
    return dict(tuple(part.strip() for part in e.split('='))
                for e in namespace['CONSOLE_SCRIPTS'])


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
    for name, target in executables().items():
        module, function = target.split(':')
        assert callable(getattr(importlib.import_module(module), function)), name


def test_console_scripts_cannot_collide_on_path():
    # pip puts console scripts on PATH: each is sma-<name>, and there is one per executable.
    assert console_scripts() == {console_script(name): target
                                 for name, target in executables().items()}


def test_ros2_run_scripts_call_the_same_functions():
    # scripts/<name>, installed under lib/sma_laguerre_control, is what `ros2 run` finds.
    assert sorted(p.name for p in (ROOT / 'scripts').iterdir()) == sorted(executables())
    for name, target in executables().items():
        script = ROOT / 'scripts' / name
        module, function = target.split(':')
        text = script.read_text()
        assert text.startswith('#!/usr/bin/env python3\n'), name
        assert f'from {module} import {function}\n' in text, name
        assert f'sys.exit({function}())' in text, name
        assert script.stat().st_mode & 0o111, f'{name} is not executable'


def test_the_versions_agree_and_the_changelog_has_this_one():
    """package.xml, setup.py, the package and the top section of CHANGELOG.rst (ROS format)."""
    import re
    import sma_laguerre_control
    version = ElementTree.parse(ROOT / 'package.xml').getroot().findtext('version')
    assert f"version='{version}'" in (ROOT / 'setup.py').read_text()
    assert sma_laguerre_control.__version__ == version
    changelog = (ROOT / 'CHANGELOG.rst').read_text().splitlines()
    assert changelog[1] == 'Changelog for package sma_laguerre_control'
    sections = [line for line in changelog if re.fullmatch(r'(\d+\.\d+\.\d+ \(\d{4}-\d\d-\d\d\)'
                                                           r'|Forthcoming)', line)]
    released = [line for line in sections if line != 'Forthcoming']
    assert released and released[0].startswith(f'{version} ('), released
