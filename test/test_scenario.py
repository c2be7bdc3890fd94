"""Scenario files: the shipped ones load; broken ones are refused naming the key."""

import math
from pathlib import Path
import re

import pytest
from sma_laguerre_control.scenario.disturbances import load_disturbances
from sma_laguerre_control.scenario.files import ScenarioError
from sma_laguerre_control.scenario.files import sim_directory
from sma_laguerre_control.scenario.references import load_reference
from sma_laguerre_control.scenario.rigs import load_rig
from sma_laguerre_control.scenario.rigs import SCHEMAS
import yaml

SIM = Path(__file__).resolve().parents[1] / 'sim'


def test_shipped_rigs_load_with_a_source_for_every_value():
    for name, kind in (('single_wire', 'single_wire'), ('antagonistic', 'antagonistic')):
        rig = load_rig(name)
        assert rig.kind == kind
        expected = sum(len(keys) for keys in SCHEMAS[kind].values())
        assert len(rig.sources) == expected
        assert all(source.strip() for source in rig.sources.values())
    assert load_rig('single_wire').wire.length == 0.21


def test_sim_directory_is_found_and_can_be_overridden(monkeypatch, tmp_path):
    assert sim_directory() == SIM
    monkeypatch.setenv('SMA_LAGUERRE_CONTROL_SIM', str(tmp_path))
    assert sim_directory() == tmp_path
    with pytest.raises(ScenarioError, match='does not exist'):
        sim_directory(tmp_path / 'missing')


def broken(tmp_path, edit):
    document = yaml.safe_load((SIM / 'rigs' / 'single_wire.yaml').read_text())
    edit(document)
    path = tmp_path / 'rig.yaml'
    path.write_text(yaml.safe_dump(document))
    return path


@pytest.mark.parametrize('edit, message', [
    (lambda d: d['wire'].update(colour={'value': 1.0, 'unit': '1', 'source': 'x'}),
     'unknown key wire.colour'),
    (lambda d: d['wire'].pop('latent_heat'), 'missing key wire.latent_heat'),
    (lambda d: d['wire']['length'].update(unit='mm'), "wire.length.unit must be 'm'"),
    (lambda d: d['wire']['length'].update(value=21.0), r'wire.length.value = 21.0 m is out of'),
    (lambda d: d['wire']['density'].update(value='87.0e6'), 'density.value must be a finite'),
    (lambda d: d['load']['mass'].update(source=' '), 'load.mass.source must name'),
    (lambda d: d['wire']['length'].pop('source'), r"wire.length: missing \['source'\]"),
    (lambda d: d.pop('sensor'), "missing section 'sensor'"),
    (lambda d: d.update(extra={}), "unknown section 'extra'"),
    (lambda d: d.update(kind='trampoline'), 'kind must be one of'),
    (lambda d: d['wire']['martensite_start'].update(value=70.0), 'Mf < Ms <= As < Af'),
])
def test_broken_rig_file_is_refused_naming_the_key(tmp_path, edit, message):
    with pytest.raises(ScenarioError, match=message):
        load_rig(broken(tmp_path, edit))


def test_unreadable_and_invalid_yaml_are_refused(tmp_path):
    with pytest.raises(ScenarioError, match='cannot read'):
        load_rig(tmp_path / 'nothing.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('wire: [unclosed')
    with pytest.raises(ScenarioError, match='not valid YAML'):
        load_rig(bad)


def test_disturbance_schedule_loads_and_broken_ones_are_refused(tmp_path):
    schedule = load_disturbances('air_blow')
    assert schedule.events[0].air_speed == 0.15
    cases = [
        ({'start': 10.0, 'end': 5.0, 'air_speed': 0.1}, 'start must be before end'),
        ({'start': 0.0, 'end': 5.0}, 'neither air_speed'),
        ({'start': 0.0, 'end': 5.0, 'air_speed': 50.0}, r'events\[0\].air_speed = 50.0'),
        ({'start': 0.0, 'end': 5.0, 'wind': 1.0}, r'unknown key events\[0\].wind'),
        ({'end': 5.0, 'air_speed': 1.0}, r'missing key events\[0\].start'),
    ]
    for event, message in cases:
        path = tmp_path / 'schedule.yaml'
        path.write_text(yaml.safe_dump({'kind': 'disturbances', 'source': 'test',
                                        'events': [event]}))
        with pytest.raises(ScenarioError, match=message):
            load_disturbances(path)


def test_reference_profiles_load_and_broken_ones_are_refused(tmp_path):
    steps = load_reference('variable_steps')
    assert steps.duration == 240.0 and len(steps.levels) == 8
    assert min(steps.levels) > 0.0 and max(steps.levels) < 4.2e-3  # inside rig A's stroke
    assert steps.value(0.0) == steps.levels[0] and steps.value(1e9) == steps.levels[-1]
    sine = load_reference('sine')
    assert sine.value(sine.period / 4) == pytest.approx(sine.offset + sine.amplitude)
    assert steps.scaled(0.5, -1e-3).levels[0] == pytest.approx(0.5 * steps.levels[0] - 1e-3)
    cases = [
        ({'profile': 'steps', 'levels': [1e-3]}, 'missing key step_duration'),
        ({'profile': 'steps', 'step_duration': 1.0, 'levels': []}, 'levels must be'),
        ({'profile': 'sine', 'amplitude': 1e-3, 'offset': 0.0, 'period': 1.0, 'phase': 1},
         "unknown key 'phase'"),
        ({'profile': 'ramp'}, 'profile must be steps, sine or chirp'),
        ({'profile': 'steps', 'step_duration': 1.0, 'levels': [5.0]}, r'levels\[0\] = 5.0'),
    ]
    for document, message in cases:
        path = tmp_path / 'profile.yaml'
        path.write_text(yaml.safe_dump({'kind': 'reference', 'source': 'test', **document}))
        with pytest.raises(ScenarioError, match=message):
            load_reference(path)


def test_the_hand_protocol_loads_each_finger_delayed():
    from sma_laguerre_control.scenario.references import load_joints_reference
    from sma_laguerre_control.scenario import load_hand, load_reference
    reference = load_joints_reference('hand_steps')
    assert reference.joints == list(load_hand('hand').joint_names)  # the hand's order
    steps = load_reference('variable_steps').scaled(0.5, -0.95e-3)
    assert reference.duration == steps.duration == 240.0  # capped: the one-joint protocol's
    assert sorted(set(reference.delays)) == reference.delays  # every finger at times of its own
    for k, delay in enumerate(reference.delays):
        # at rest on the first level before its start: no step of its own there
        assert reference.value(k, delay - 1e-3) == reference.rests[k] == steps.value(0.0)
        for t in (0.0, 29.9, 30.0, 100.0):
            assert reference.value(k, delay + t) == steps.value(t)
    out = [math.nan] * 5
    assert reference.values(40.0, out) is out and out[0] == steps.value(40.0)


def test_a_broken_joints_reference_names_the_joint_and_the_key(tmp_path):
    from sma_laguerre_control.scenario.references import load_joints_reference
    head = 'kind: joints_reference\nsource: test\njoints:\n'
    for body, words in (
            ('  thumb: {scale: 0.5}\n', "joint 'thumb': give at least its profile"),
            ('  thumb: {profile: variable_steps, delay: -1.0}\n', "joint 'thumb': delay"),
            ('  thumb: {profile: no_such_profile}\n', "joint 'thumb'"),
            ('  thumb: {profile: variable_steps, lag: 1.0}\n', "unknown key 'lag'"),
            ('  thumb: {profile: variable_steps}\nduration: -1.0\n', 'duration')):
        path = tmp_path / 'hand.yaml'
        path.write_text(head + body)
        with pytest.raises(ScenarioError, match=re.escape(words)):
            load_joints_reference(path)
