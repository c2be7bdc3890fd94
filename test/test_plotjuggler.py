"""config/plotjuggler_layout.xml: a PlotJuggler 3 layout of topics the package really publishes."""

import ast
import os
from pathlib import Path
import re
import runpy
import xml.etree.ElementTree as ElementTree

import pytest
import setuptools
from sma_laguerre_control import contract
import yaml

ROOT = Path(__file__).resolve().parents[1]
LAYOUT = ROOT / 'config' / 'plotjuggler_layout.xml'
NODES = ROOT / 'sma_laguerre_control' / 'nodes'
FIELDS = {  # what PlotJuggler's ROS 2 parser names the numbers of each message type
    'JointState': re.compile(r'(?P<joint>[^/]+)/(position|velocity|effort)'),
    'Float64': re.compile(r'data'),
    'Float64MultiArray': re.compile(r'data\[(?P<index>\d+)\]'),
}


def published():
    """Return {topic resolved in the root namespace: message class name} from the nodes' code."""
    topics = {}
    for path in sorted(NODES.rglob('*.py')):
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and node.func.attr == 'create_publisher'):
                kind, name = node.args[0], node.args[1]
                assert isinstance(kind, ast.Name) and isinstance(name, ast.Name), path
                topic = getattr(contract, name.id)
                if topic.startswith('~/'):  # private: the recorder's, as recorder/progress
                    topic = contract.RECORDER_PROGRESS
                topics['/' + topic.lstrip('/')] = kind.id
    return topics


def joint_names():
    """Return the joint names the package puts in JointState messages, from the code."""
    from sma_laguerre_control.nodes.plant import WIRING
    names = {wiring.name for wiring in WIRING.values()}
    for path in sorted(NODES.rglob('*.py')):  # JointState(name=['reference'], ...)
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and getattr(node.func, 'id', '') == 'JointState':
                for keyword in node.keywords:
                    if keyword.arg == 'name' and isinstance(keyword.value, ast.List):
                        names.update(e.value for e in keyword.value.elts
                                     if isinstance(e, ast.Constant))
    return names


def layout():
    return ElementTree.parse(LAYOUT).getroot()


def curves():
    return [curve.get('name') for curve in layout().iter('curve')]


def test_the_layout_is_a_plotjuggler_layout():
    root = layout()
    assert root.tag == 'root'
    widget = root.find('tabbed_widget')
    assert widget.get('parent') == 'main_window'
    tabs = widget.findall('Tab')
    assert [t.get('tab_name') for t in tabs] == ['rig A', 'weights', 'rig B', 'self-sensing']
    for tab in tabs:
        assert tab.get('containers') == '1' and len(tab.findall('Container')) == 1
        splitter = tab.find('Container/DockSplitter')
        areas = splitter.findall('DockArea')
        assert int(splitter.get('count')) == len(areas) == len(splitter.get('sizes').split(';'))
        assert sum(float(s) for s in splitter.get('sizes').split(';')) == pytest.approx(1.0)
        for area in areas:
            plot = area.find('plot')
            assert plot.get('mode') == 'TimeSeries' and plot.findall('curve')
            assert all(re.fullmatch('#[0-9a-f]{6}', c.get('color')) for c in plot.iter('curve'))
    assert 0 <= int(widget.find('currentTabIndex').get('index')) < len(tabs)
    streamer = root.find('previouslyLoaded_Streamer').get('name')
    assert root.find(f"Plugins/plugin[@ID='{streamer}']") is not None


def test_every_curve_is_a_number_the_package_publishes():
    topics = published()
    assert {'/joint_states', '/voltage_command', '/laguerre_weights'} <= set(topics)
    joints = joint_names()
    assert {'wire', 'slider', 'reference'} <= joints
    orders = [yaml.safe_load(path.read_text())['/**']['ros__parameters'].get('laguerre_order')
              for path in sorted((ROOT / 'config').glob('*.yaml'))]
    largest = max(order for order in orders if order)
    for name in curves():
        topic = next((t for t in topics if name.startswith(t + '/')), None)
        assert topic is not None, f'{name}: no topic of the package'
        field = FIELDS[topics[topic]].fullmatch(name[len(topic) + 1:])
        assert field, f'{name}: not a field of {topics[topic]}'
        if 'joint' in field.groupdict():
            assert field['joint'] in joints, name
        if 'index' in field.groupdict():  # the weights: data[0] is the time, then N weights
            assert contract.WEIGHTS_OFFSET <= int(field['index']) < (
                contract.WEIGHTS_OFFSET + largest), name
    # the streamer subscribes to exactly the topics of the curves
    used = {t for t in topics for name in curves() if name.startswith(t + '/')}
    selected = layout().find("Plugins/plugin[@ID='ROS2 Topic Subscriber']/selected_topics")
    assert set(selected.get('value').split(';')) == used


def test_the_check_finds_a_foreign_curve(tmp_path, monkeypatch):
    text = LAYOUT.read_text().replace('/voltage_command/data', '/cmd_vel/linear/x', 1)
    (tmp_path / 'layout.xml').write_text(text)
    monkeypatch.setattr(__import__(__name__), 'LAYOUT', tmp_path / 'layout.xml')
    with pytest.raises(AssertionError, match='/cmd_vel/linear/x: no topic of the package'):
        test_every_curve_is_a_number_the_package_publishes()


def test_setup_installs_the_layout_with_the_config(monkeypatch):
    captured = {}
    monkeypatch.setattr(setuptools, 'setup', lambda **kwargs: captured.update(kwargs))
    monkeypatch.chdir(ROOT)
    runpy.run_path(str(ROOT / 'setup.py'), run_name='__main__')
    installed = {os.path.join(folder, os.path.basename(path))
                 for folder, paths in captured['data_files'] for path in paths}
    assert 'share/sma_laguerre_control/config/plotjuggler_layout.xml' in installed
    assert 'share/sma_laguerre_control/config/single_wire.yaml' in installed
