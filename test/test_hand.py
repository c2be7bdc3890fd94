"""A hand: several joints in one rig file and one plant; its fingers, refusals and tuning."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from sma_laguerre_control.cli import characterize, tune
from sma_laguerre_control.experiments import characterization as ch
from sma_laguerre_control.experiments import runs as ex
from sma_laguerre_control.experiments.tuning import (flat_parameters, hand_config_mismatches,
                                                     rig_step)
from sma_laguerre_control.plant import (AntagonisticPair, Hand, joint_seeds, MeasuredHand,
                                        MeasuredPlant, SingleWire)
from sma_laguerre_control.scenario import (HandRig, load_any_rig, load_hand, load_rig, Rig,
                                           ScenarioError)
from sma_laguerre_control.scenario.rigs import SCHEMAS
import yaml

ROOT = Path(__file__).resolve().parents[1]
SIM = ROOT / 'sim'
DT = 1e-3
FINGERS = ('thumb', 'index', 'middle', 'ring', 'little')


@pytest.fixture(scope='module')
def hand():
    return load_hand('hand')


def test_shipped_hand_loads_with_a_source_for_every_value(hand):
    assert isinstance(hand, HandRig) and hand.kind == 'hand'
    assert hand.joint_names == FINGERS
    assert hand.wires == tuple(f'{f}_{side}' for f in FINGERS for side in ('left', 'right'))
    expected = sum(len(keys) for keys in SCHEMAS['antagonistic'].values())
    rig_b = load_rig('antagonistic')
    lengths = set()
    for joint in hand.joints:
        rig = joint.rig
        assert isinstance(rig, Rig) and rig.kind == joint.kind == 'antagonistic'
        assert joint.base == rig_b.path
        assert len(rig.sources) == expected and all(s.strip() for s in rig.sources.values())
        assert rig.ambient == hand.ambient and rig.supply_limit == hand.supply_limit == 3.0
        wire = rig.wire
        assert 0.12 <= wire.length <= 0.25 and wire.diameter == 200e-6
        lengths.add(wire.length)
        # Dynalloy's 31.5 ohm/m, and leads that make the paper's 8 ohm (0.4 A at 3 V)
        assert wire.resistance_martensite == pytest.approx(31.5 * wire.length)
        assert wire.resistance_martensite + wire.lead_resistance == pytest.approx(8.0)
        assert wire.density == rig_b.wire.density  # what is not overridden is rig B's
        assert rig.sources['wire.density'] == rig_b.sources['wire.density']
    assert len(lengths) == len(FINGERS)  # every finger has wires of its own length
    assert len({j.rig.spring_stiffness for j in hand.joints}) > 1
    assert len({j.rig.sensor['noise_std'] for j in hand.joints}) > 1


def test_load_rig_refuses_a_hand_and_load_any_rig_takes_both():
    with pytest.raises(ScenarioError, match=r'hand\.yaml: kind must be one of .*load_hand'):
        load_rig('hand')
    assert isinstance(load_any_rig('hand'), HandRig)
    assert load_any_rig('antagonistic') == load_rig('antagonistic')
    assert load_any_rig('single_wire') == load_rig('single_wire')


def test_joints_wires_and_split(hand):
    plant = hand.build()
    assert plant.joints == FINGERS and plant.wires == hand.wires and plant.channels == 10
    assert [plant.wires[s] for s in plant.slices] == [
        (f'{f}_left', f'{f}_right') for f in FINGERS]
    assert isinstance(plant.rig('index'), AntagonisticPair) and plant.rig(1) is plant.rigs[1]
    assert plant.wire_states[2] is plant.rig('index').left
    assert plant.wire_states[3] is plant.rig('index').right
    voltages = plant.split([-1.5, 2.0, 0.0, -3.0, math.nan])
    np.testing.assert_array_equal(voltages, [1.5, 0.0, 0.0, 2.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match='5 commands'):
        plant.split([1.0, 2.0])
    with pytest.raises(KeyError, match="no joint 'pinky'"):
        plant.rig('pinky')


def test_apply_drives_each_joint_and_shares_the_air(hand):
    plant = hand.build()
    assert plant.displacement.shape == (5,) and not plant.displacement.any()
    for _ in range(2000):
        x = plant.apply(plant.split([0.0, 3.0, 0.0, -3.0, 0.0]), DT)
    assert x.shape == (5,) and plant.time == pytest.approx(2.0)
    np.testing.assert_array_equal(x, plant.displacement)
    assert plant.velocity.shape == (5,)
    assert plant.rig('index').right.temperature > 40.0
    assert plant.rig('ring').left.temperature > 40.0
    assert plant.currents.shape == plant.temperatures.shape == (10,)
    assert plant.currents[plant.wires.index('index_right')] > 0.3
    plant.air_speed = 0.15
    plant.ambient_temperature = 30.0
    assert all(r.air_speed == 0.15 and r.ambient_temperature == 30.0 for r in plant.rigs)
    assert plant.air_speed == 0.15 and plant.ambient_temperature == 30.0
    with pytest.raises(ValueError, match='air speed'):
        plant.air_speed = 50.0
    assert all(r.air_speed == 0.15 for r in plant.rigs)


@pytest.mark.parametrize('wire, voltage', [(0, math.nan), (5, -0.1), (9, 3.01), (4, math.inf)])
def test_bad_voltage_is_refused_naming_the_wire_and_nothing_is_integrated(hand, wire, voltage):
    plant = hand.build()
    plant.apply(np.full(10, 1.0), DT)
    state = (plant.time, list(plant.temperatures), list(plant.displacement))
    voltages = np.full(10, 2.0)
    voltages[wire] = voltage
    name = hand.wires[wire]
    with pytest.raises(ValueError, match=rf'{name} voltage must lie in \[0, 3\] V'):
        plant.apply(voltages, DT)
    assert (plant.time, list(plant.temperatures), list(plant.displacement)) == state


def test_bad_dt_and_count_are_refused(hand):
    plant = hand.build()
    for dt in (0.0, -1e-3, math.nan, math.inf):
        with pytest.raises(ValueError, match='dt'):
            plant.apply(np.zeros(10), dt)
    with pytest.raises(ValueError, match='10 voltages'):
        plant.apply(np.zeros(9), DT)
    assert plant.time == 0.0


def test_hand_refuses_bad_joints():
    rig_a, rig_b = load_rig('single_wire'), load_rig('antagonistic')
    with pytest.raises(ValueError, match='at least one joint'):
        Hand([])
    with pytest.raises(ValueError, match="got 'Index'"):
        Hand([('Index', rig_b)])
    for name in ('index_', 'in__dex', '1index', 'index finger', ''):
        with pytest.raises(ValueError, match='joint name'):
            Hand([(name, rig_b)])
    with pytest.raises(ValueError, match="'index' is given twice"):
        Hand([('index', rig_b), ('index', rig_b)])
    with pytest.raises(ValueError, match="joint 'index': a joint is one of"):
        Hand([('index', dataclasses.replace(rig_b, kind='trampoline'))])
    warm = dataclasses.replace(rig_a, ambient=dataclasses.replace(rig_a.ambient, temperature=30))
    with pytest.raises(ValueError, match="joint 'thumb': the ambient and the supply limit"):
        Hand([('index', rig_b), ('thumb', warm)])
    with pytest.raises(ValueError, match="the hand's"):
        Hand([('index', rig_b), ('thumb', dataclasses.replace(rig_a, supply_limit=5.0))])


def voltages_for(channels, seconds=6.0, seed=0):
    """Return a voltage per sample and wire: holds, ramps and random levels in [0, 3] V."""
    rng = np.random.default_rng(seed)
    n = int(seconds / DT)
    levels = rng.uniform(0.0, 3.0, size=(n // 500 + 1, channels))
    out = np.repeat(levels, 500, axis=0)[:n]
    out[: n // 3] = 3.0 * np.linspace(0.0, 1.0, n // 3)[:, None]  # a ramp from 0 to 3 V
    return out


@pytest.mark.parametrize('name, cls', [('single_wire', SingleWire),
                                       ('antagonistic', AntagonisticPair)])
def test_a_hand_of_one_joint_is_that_rig_bit_for_bit(tmp_path, name, cls):
    """The same displacements, temperatures and velocities as the rig alone, to the bit."""
    document = yaml.safe_load((SIM / 'rigs' / f'{name}.yaml').read_text())
    sections = {k: v for k, v in document.items()
                if k not in ('kind', 'description', 'ambient', 'drive')}
    joint = {'name': 'finger', 'kind': name, **sections}
    path = tmp_path / 'one.yaml'
    path.write_text(yaml.safe_dump({'kind': 'hand', 'ambient': document['ambient'],
                                    'drive': document['drive'], 'joints': [joint]}))
    rig = load_rig(name)
    loaded = load_hand(path).joints[0].rig
    for field in ('wire', 'ambient', 'supply_limit', 'sensor', 'load_mass', 'prestrain',
                  'initial_stress', 'spring_stiffness', 'spring_rest_position', 'sources'):
        assert getattr(loaded, field) == getattr(rig, field), field
    for hand in (load_hand(path).build(), Hand([('finger', rig)])):
        alone = cls(rig)
        assert hand.wires == (('finger_wire',) if name == 'single_wire'
                              else ('finger_left', 'finger_right'))
        for v in voltages_for(alone.channels):
            x = hand.apply(v, DT)
            assert x[0] == alone.apply([float(u) for u in v], DT)
            assert hand.velocity[0] == alone.velocity
        assert list(hand.temperatures) == [w.temperature for w in (
            (alone.wire,) if name == 'single_wire' else (alone.left, alone.right))]
        assert hand.time == alone.time


def test_driving_one_finger_moves_no_other(hand):
    """Independence: a finger alone, or beside others driven at random, moves the same."""
    quiet, busy = hand.build(), hand.build()
    noise = voltages_for(10, seconds=4.0, seed=5)
    index = quiet.slices[1]
    noise[:, index] = (0.0, 3.0)  # the index's right wire; the others at random
    drive = np.zeros(10)
    drive[index] = (0.0, 3.0)
    for v in noise:
        x = quiet.apply(drive, DT)
        assert busy.apply(v, DT)[1] == x[1]  # the index, whatever the others do
    assert np.count_nonzero(quiet.displacement) == 1 and quiet.displacement[1] != 0.0
    others = [t for i, t in enumerate(quiet.temperatures) if i not in (2, 3)]
    assert others == [hand.ambient.temperature] * 8
    assert all(t > 40.0 for i, t in enumerate(busy.temperatures) if i not in (2, 3))  # driven


@pytest.mark.slow
def test_the_measured_hand_is_reproducible_for_a_seed(hand):
    spec = ex.Spec('hand', 'hand', rig='hand', seed=3)
    commands = np.tile([1.0, -2.0, 3.0, -3.0, 2.5], (1500, 1))

    def run(plant):
        return np.array([plant.step(c, DT) for c in commands])

    first, second = ex.make_plant(spec), ex.make_plant(spec)
    assert isinstance(first, MeasuredHand) and isinstance(first.rig, Hand)
    np.testing.assert_array_equal(run(first), run(second))
    other = run(ex.make_plant(dataclasses.replace(spec, seed=4)))
    assert not np.array_equal(run(ex.make_plant(spec)), other)
    seeds = joint_seeds(3, 5)
    assert len(set(seeds)) == 5 and seeds[:2] == joint_seeds(3, 2)  # not on how many follow
    assert joint_seeds(None, 2) == [None, None]
    sensors = first.sensor.sensors
    assert [s.noise_std for s in sensors] == [j.rig.sensor['noise_std'] for j in hand.joints]
    truth = first.rig.displacement
    measured = first.sensor.measure(truth)
    assert np.all(np.abs(measured - truth) < 50e-6)
    assert isinstance(ex.make_plant(ex.Spec('one', 'one')), MeasuredPlant)  # one joint: as ever


def test_a_disturbance_schedule_blows_on_every_finger():
    plant = ex.make_plant(ex.Spec('hand', 'hand', rig='hand', disturbances='air_blow'))
    schedule = plant.schedule
    event = schedule.events[0]
    schedule.apply(plant.plant.rig, event.start)
    assert all(r.air_speed == event.air_speed for r in plant.plant.rig.rigs)


def document():
    return yaml.safe_load((SIM / 'rigs' / 'hand.yaml').read_text())


def write(tmp_path, edit):
    doc = document()
    edit(doc)
    path = tmp_path / 'broken_hand.yaml'
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def joint(doc, name):
    return next(j for j in doc['joints'] if j['name'] == name)


ENTRY = {'value': 1.0, 'unit': '1', 'source': 'x'}


@pytest.mark.parametrize('edit, message', [
    # the hand's own sections
    (lambda d: d.pop('ambient'), "missing section 'ambient'"),
    (lambda d: d['ambient']['temperature'].update(unit='K'), 'ambient.temperature.unit must be'),
    (lambda d: d['drive']['supply_limit'].update(value=100.0), 'supply_limit.value = 100.0 V'),
    (lambda d: d.update(extra={}), "unknown section 'extra' for a hand"),
    (lambda d: d.update(joints=[]), 'joints must be a list of one joint or more'),
    # names and kinds
    (lambda d: d['joints'][0].update(name='Thumb'), r"joints\[0\].name: .*got 'Thumb'"),
    (lambda d: d['joints'][2].pop('name'), r'joints\[2\].name: .*got None'),
    (lambda d: d['joints'][3].update(name='index'),
     r"joint 'index': duplicate joint name \(joints\[1\] and joints\[3\]\)"),
    (lambda d: joint(d, 'middle').update(kind='trampoline'), "joint 'middle': kind must be one"),
    (lambda d: joint(d, 'middle').update(kind='hand'), "joint 'middle': kind must be one"),
    (lambda d: joint(d, 'thumb').update(colour='red'), "joint 'thumb': unknown key 'colour'"),
    # the hand's air and supply are not a joint's
    (lambda d: joint(d, 'thumb').update(ambient={}), "joint 'thumb': ambient is the hand's"),
    (lambda d: joint(d, 'thumb')['overrides'].update(drive={}),
     "joint 'thumb': overrides.drive: drive is the hand's"),
    # overrides: every refusal of a rig file, with the joint named
    (lambda d: joint(d, 'thumb')['overrides']['wire'].update(colour=ENTRY),
     "joint 'thumb': overrides: unknown key wire.colour"),
    (lambda d: joint(d, 'thumb')['overrides'].update(load={'mass': ENTRY}),
     "joint 'thumb': overrides: unknown section 'load' for a joint of kind antagonistic"),
    (lambda d: joint(d, 'index')['overrides']['wire']['length'].update(unit='mm'),
     "joint 'index': overrides: wire.length.unit must be 'm'"),
    (lambda d: joint(d, 'index')['overrides']['wire']['length'].update(value=21.0),
     r"joint 'index': overrides: wire.length.value = 21.0 m is out of range"),
    (lambda d: joint(d, 'index')['overrides']['wire']['length'].update(value='0.2'),
     "joint 'index': overrides: wire.length.value must be a finite number"),
    (lambda d: joint(d, 'ring')['overrides']['mechanics']['spring_stiffness'].update(source=''),
     "joint 'ring': overrides: mechanics.spring_stiffness.source must name"),
    (lambda d: joint(d, 'ring')['overrides']['sensor']['noise_std'].pop('unit'),
     r"joint 'ring': overrides: sensor.noise_std: missing \['unit'\]"),
    (lambda d: joint(d, 'little')['overrides']['wire'].update(
        martensite_start={'value': 70.0, 'unit': 'degC', 'source': 'x'}),
     "joint 'little': wire transformation temperatures must satisfy Mf < Ms <= As < Af"),
    (lambda d: joint(d, 'little').update(overrides=[1]), "joint 'little': overrides must be a"),
    # bases
    (lambda d: joint(d, 'thumb').update(base='nothing'),
     r"joint 'thumb': base: .*nothing.yaml: cannot read"),
    (lambda d: joint(d, 'thumb').update(base='single_wire'),
     "joint 'thumb': kind antagonistic, but its base .*single_wire.yaml is a single_wire rig"),
    (lambda d: joint(d, 'thumb').update(base='hand'),
     "joint 'thumb': base: .*hand.yaml: kind must be one of"),
    (lambda d: joint(d, 'thumb').update(base=3), "joint 'thumb': base must name a rig file"),
    (lambda d: joint(d, 'thumb').update(wire={}), "joint 'thumb': a joint has a base .* not both"),
    (lambda d: joint(d, 'thumb').pop('base'), "joint 'thumb': overrides need a base"),
])
def test_broken_hand_file_is_refused_naming_the_file_joint_and_key(tmp_path, edit, message):
    path = write(tmp_path, edit)
    with pytest.raises(ScenarioError, match=message) as refused:
        load_hand(path)
    assert str(refused.value).startswith(f'{path}: ')


def inline_joint(name='finger', kind='single_wire', drop=None):
    """Return a joint with every section of rig A in full, less ``drop`` (section or key)."""
    rig = yaml.safe_load((SIM / 'rigs' / f'{kind}.yaml').read_text())
    out = {'name': name, 'kind': kind, **{k: v for k, v in rig.items()
                                          if k not in ('kind', 'description', 'ambient', 'drive')}}
    if drop in out:
        out.pop(drop)
    elif drop:
        section, key = drop.split('.')
        out[section].pop(key)
    return out


@pytest.mark.parametrize('drop, message', [
    ('sensor', "joint 'finger': missing section 'sensor'"),
    ('wire.latent_heat', "joint 'finger': missing key wire.latent_heat"),
    ('load', "joint 'finger': missing section 'load'"),
])
def test_an_inline_joint_needs_every_section(tmp_path, drop, message):
    path = write(tmp_path, lambda d: d['joints'].append(inline_joint(drop=drop)))
    with pytest.raises(ScenarioError, match=message):
        load_hand(path)


def test_joints_of_both_kinds_and_bases_by_path(tmp_path):
    """A single wire in full beside pairs; a base given as a path relative to the hand file."""
    (tmp_path / 'pair.yaml').write_text((SIM / 'rigs' / 'antagonistic.yaml').read_text())

    def edit(d):
        joint(d, 'thumb')['base'] = 'pair.yaml'
        d['joints'].append(inline_joint('wrist'))

    rig = load_hand(write(tmp_path, edit))
    assert rig.joint('thumb').base == tmp_path / 'pair.yaml'
    assert rig.joint('wrist').kind == 'single_wire' and rig.joint('wrist').base is None
    assert rig.joint('wrist').rig.ambient == rig.ambient  # the hand's, not rig A's file's
    plant = rig.build()
    assert plant.wires[-1] == 'wrist_wire' and plant.channels == 11
    assert isinstance(plant.rig('wrist'), SingleWire)
    np.testing.assert_array_equal(plant.split([1.0, 0, 0, 0, 0, 2.0])[-3:], [0.0, 0.0, 2.0])
    with pytest.raises(KeyError, match="no joint 'pinky'"):
        rig.joint('pinky')


@pytest.fixture(scope='module')
def figures(hand):
    return ch.hand_figures(hand)


@pytest.mark.slow
def test_every_finger_strokes_both_ways_with_3_v_and_cools(figures):
    """Each finger is controllable with 3 V as rig B is: > 0.8 mm each way, and it cools."""
    for name in FINGERS:
        finger = figures.joint(name)
        assert finger.stroke_positive > 0.8e-3, name
        assert finger.stroke_negative < -0.8e-3, name
        assert finger.rise_positive < 15.0 and finger.rise_negative < 15.0, name
        assert 5.0 <= finger.cooling_positive <= 40.0, name
        assert 5.0 <= finger.cooling_negative <= 40.0, name
        assert finger.peak_temperature < 130.0, name  # the model's validity (rigs.md)
        assert 0.3 <= finger.peak_current <= 0.5, name  # the paper's 0.4 A
    assert len(figures.lines()) == 5


@pytest.mark.slow
def test_driving_one_finger_alone_moves_no_other_joint(figures):
    assert [figures.joint(name).coupling for name in FINGERS] == [0.0] * 5


def test_characterize_hand_refuses_a_rig_that_is_not_a_hand(capsys):
    assert characterize.main(['--hand', 'antagonistic']) == 2
    assert 'takes one of kind hand' in capsys.readouterr().err
    assert characterize.main(['--hand', '/proc/none.yaml']) == 2
    assert '/proc/none.yaml: cannot read' in capsys.readouterr().err


@pytest.fixture(scope='module')
def tuning(hand):
    return ex.tuned_hand(hand)  # tune_hand's, cached per file


@pytest.mark.slow
def test_tune_hand_tunes_each_joint_from_its_own_step(hand, tuning):
    assert [j.name for j in tuning.joints] == list(FINGERS)
    assert ex.tuned_hand(hand) is tuning
    record = rig_step(hand.joint('ring').rig, seed=joint_seeds(0, 5)[3])  # its own step
    ring = tuning.joint('ring')
    assert ring.model.change == pytest.approx(record[2][-3000:].mean(), rel=0.01)
    for joint in tuning.joints:
        assert joint.recommendation.static_gain == pytest.approx(joint.model.change / 3.0,
                                                                 rel=0.05)
    assert tuning.model_period == min(j.recommendation.model_period for j in tuning.joints)
    settings = tuning.settings()
    assert list(settings) == ['model_period'] + [
        f'{f}.{key}' for f in FINGERS for key in ('laguerre_time_constant', 'static_gain')]
    assert tuning.joint_settings('index') == {
        'laguerre_time_constant': settings['index.laguerre_time_constant'],
        'model_period': tuning.model_period, 'static_gain': settings['index.static_gain']}
    gains = [settings[f'{f}.static_gain'] for f in FINGERS]
    assert len(set(gains)) > 1  # the fingers differ


@pytest.mark.slow
def test_tune_prints_per_joint_keys_for_a_parameter_file(tuning, capsys, monkeypatch):
    monkeypatch.setattr(tune, 'tune_hand', lambda *args: tuning)
    assert tune.main(['--rig', 'hand']) == 0
    out = capsys.readouterr().out
    for name in FINGERS:
        assert out.count(f'{name}: open-loop step of 3 (voltage)') == 1
    block = out[out.index('robust profile settings'):].split('\n', 1)[1]
    assert flat_parameters(yaml.safe_load(block)) == tuning.settings()
    assert tune.main(['--rig', str(ROOT / 'nothing' / 'hand.yaml')]) == 2


@pytest.mark.slow
def test_the_hand_config_check_finds_what_is_missing_or_different(tuning, tmp_path):
    settings = tuning.settings()
    nested = {'model_period': settings['model_period'], 'sample_rate': 1000.0}
    for name in FINGERS:
        nested[name] = {key: settings[f'{name}.{key}']
                        for key in ('laguerre_time_constant', 'static_gain')}
    config = tmp_path / 'hand.yaml'
    config.write_text(yaml.safe_dump({'/**': {'ros__parameters': nested}}))
    assert hand_config_mismatches(config, tuning) == []
    config.write_text(yaml.safe_dump({'/**': {'ros__parameters': settings}}))  # dotted keys
    assert hand_config_mismatches(config, tuning) == []
    nested['ring']['static_gain'] = 1e-3
    del nested['thumb']['laguerre_time_constant']
    config.write_text(yaml.safe_dump({'/**': {'ros__parameters': nested}}))
    problems = hand_config_mismatches(config, tuning)
    assert len(problems) == 2
    assert 'thumb.laguerre_time_constant: missing' in problems[0]
    assert f'ring.static_gain: 0.001; tune recommends {settings["ring.static_gain"]!r}' in (
        problems[1])
    config.write_text(yaml.safe_dump({'controller': {'ros__parameters': nested}}))
    assert hand_config_mismatches(config, tuning) == [f'{config}: no /** ros__parameters']


def test_config_hand_holds_what_tune_recommends(tuning):
    """config/hand.yaml, once it exists, holds the hand's tuned settings under /**."""
    config = ROOT / 'config' / 'hand.yaml'
    if not config.exists():
        pytest.skip('config/hand.yaml is not written yet')
    assert hand_config_mismatches(config, tuning) == []
