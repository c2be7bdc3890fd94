"""analyze reads bags of several joints: it judges each joint and the hand, refuses bad ones."""

import csv
import json
import math

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from sma_laguerre_control import analysis, contract
from sma_laguerre_control.cli import analyze

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
TYPES = TYPESTORE.types
DT = 1e-3
SECONDS = 4.0
JOINTS = ('thumb', 'index', 'middle', 'ring', 'little')
ORDER = 2
"""Laguerre weights per joint."""
LEFT, RIGHT = 0.5, 1.5
"""The wire voltages of every pair (V): both wires driven, so the effort is their difference."""


def hand_run(count):
    """
    Return t, references (K, n) and outputs (K, n) of a known run of K joints.

    Joint k steps to (1 + 0.5 k) mm at 0 s, then to (0.5 + 0.25 k) mm at 1.5 + 0.4 k s, a
    first-order response of time constant 0.1 + 0.03 k s to each. The times are the
    samples' stamps (integer ns) as seconds.
    """
    ns = np.arange(int(round(SECONDS / DT))) * int(round(DT * 1e9))
    t = (ns // 1_000_000_000) + (ns % 1_000_000_000) * 1e-9  # as a bag's stamps read
    references, outputs = [], []
    for k in range(count):
        first, second, at, tau = 1e-3 + 0.5e-3 * k, 0.5e-3 + 0.25e-3 * k, 1.5 + 0.4 * k, \
            0.1 + 0.03 * k
        reference = np.where(t < at - DT / 2, first, second)
        before = first * (1 - np.exp(-at / tau))
        y = np.where(t < at - DT / 2, first * (1 - np.exp(-t / tau)),
                     second + (before - second) * np.exp(-(t - at) / tau))
        references.append(reference)
        outputs.append(y)
    return t, np.array(references), np.array(outputs)


def efforts(count):
    """Return each joint's applied effort, V: right - left of its pair, signed, one each."""
    return np.array([(RIGHT - LEFT) * (1.0 + 0.5 * k) * (-1) ** k for k in range(count)])


def expected(count):
    """Return each joint's criteria, computed from the arrays of the run."""
    t, references, outputs = hand_run(count)
    return [analysis.steps(t, references[k], outputs[k]) for k in range(count)]


def stamp(ns):
    sec, nanosec = divmod(ns, 1_000_000_000)
    return TYPES['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec)


def joint_state(ns, names, positions, effort=None):
    """Return a JointState stamped ns of the joints named, as the nodes publish it."""
    return TYPES['sensor_msgs/msg/JointState'](
        header=TYPES['std_msgs/msg/Header'](stamp=stamp(ns), frame_id=''), name=list(names),
        position=np.array(positions, dtype=float), velocity=np.zeros(len(positions)),
        effort=np.array([] if effort is None else effort, dtype=float))


def array(values, dims, offset=0):
    """Return a Float64MultiArray of the contract's dims (a list of their fields)."""
    layout = TYPES['std_msgs/msg/MultiArrayLayout'](
        dim=[TYPES['std_msgs/msg/MultiArrayDimension'](**d) for d in dims], data_offset=offset)
    return TYPES['std_msgs/msg/Float64MultiArray'](layout=layout,
                                                   data=np.array(values, dtype=float))


def hand_messages(count, references='stamped', wires=True, weights=True):
    """
    Yield (topic, type, receive ns, message) of the known run of K joints, as a hand publishes.

    joint_states per sample; joint_commands (joint k: k + sample % 4), laguerre_weights (C_k =
    [10 k + 1, -sample]) and wire_voltages (every pair LEFT, RIGHT) after it; the references
    as reference_stamped (every sample, the K joints) or joint_references (the K joints at
    0 s, then each joint alone, by name, at its step).
    """
    names = JOINTS[:count]
    t, refs, outputs = hand_run(count)
    effort = efforts(count)
    js, multi = 'sensor_msgs/msg/JointState', 'std_msgs/msg/Float64MultiArray'
    dims = contract.weights_dimensions(count, ORDER)
    if references == 'received':
        yield '/joint_references', js, 0, joint_state(0, names, refs[:, 0])
    for i in range(t.size):
        ns = int(round(t[i] * 1e9))
        if references == 'stamped':
            yield '/reference_stamped', js, ns, joint_state(ns, names, refs[:, i])
        elif references == 'received' and i:
            for k in np.flatnonzero(refs[:, i] != refs[:, i - 1]):
                yield '/joint_references', js, ns, joint_state(ns, [names[k]], [refs[k, i]])
        yield '/joint_states', js, ns, joint_state(ns, names, outputs[:, i], effort)
        if weights:
            data = [t[i]] + [v for k in range(count) for v in (10.0 * k + 1.0, -float(i))]
            yield '/laguerre_weights', multi, ns + 10, array(data, dims, 1)
        yield '/joint_commands', multi, ns + 20, array(
            [k + i % 4 for k in range(count)], [contract.array_dimension('joints', count)])
        if wires:
            yield '/wire_voltages', multi, ns + 30, array(
                [LEFT, RIGHT] * count, [contract.array_dimension('wires', 2 * count)])


def write_bag(path, items, storage=StoragePlugin.MCAP, little_endian=True):
    """Write (topic, type, receive ns, message) items as a closed bag; return its path."""
    with Writer(path, version=9, storage_plugin=storage) as writer:
        connections = {}
        for topic, kind, ns, message in items:
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, kind, typestore=TYPESTORE)
            writer.write(connections[topic], ns,
                         TYPESTORE.serialize_cdr(message, kind, little_endian=little_endian))
    return path


def one_line_error(capsys):
    """Return the stderr of a command, checked to be one line naming the command."""
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and err.startswith('analyze: ') and 'Traceback' not in err, err
    return err


@pytest.mark.slow
@pytest.mark.parametrize('count, references, storage', [
    (3, 'stamped', StoragePlugin.MCAP), (3, 'received', StoragePlugin.SQLITE3),
    (5, 'stamped', StoragePlugin.SQLITE3), (5, 'received', StoragePlugin.MCAP)])
def test_bags_of_several_joints_read_to_the_known_answer(tmp_path, count, references,
                                                         storage):
    path = write_bag(tmp_path / 'bag', hand_messages(count, references), storage)
    assert analysis.bag_joints(path)[0] == JOINTS[:count]
    hand = analysis.read_joints(path)
    t, refs, outputs = hand_run(count)
    assert hand.names == JOINTS[:count] and hand.missing == []
    assert hand.duplicates == {} and hand.unreadable == {}
    np.testing.assert_array_equal(hand.time, t)
    for k, (name, want) in enumerate(zip(JOINTS, expected(count))):
        signals = hand.joints[name]
        np.testing.assert_array_equal(signals.reference, refs[k])
        np.testing.assert_array_equal(signals.output, outputs[k])
        assert np.all(signals.applied == efforts(count)[k])
        assert np.all(signals.command == k + np.arange(t.size) % 4)
        assert signals.weights.shape == (t.size, ORDER)
        assert np.all(signals.weights[:, 0] == 10.0 * k + 1.0)
        assert np.all(signals.weights[:, 1] == -np.arange(t.size))
        np.testing.assert_array_equal(signals.weights_time, t)
        rows = analysis.steps(signals.time, signals.reference, signals.output)
        assert [r.as_dict() for r in rows] == [r.as_dict() for r in want]
        # the known answer of a first-order response: 5 % band at -ln(0.05) tau = 3.0 tau
        assert [r.start_s for r in rows] == pytest.approx([0.0, 1.5 + 0.4 * k])
        assert [r.settling_time_s for r in rows] == pytest.approx(
            [3.0 * (0.1 + 0.03 * k)] * 2, abs=0.03)
    assert hand.wire_voltages.shape == (t.size, 2 * count)
    assert np.all(hand.wire_voltages == [LEFT, RIGHT] * count)


@pytest.mark.slow
@pytest.mark.parametrize('case', ['rosbags reader', 'big endian'])
def test_the_raw_reading_gives_what_deserialising_gives(tmp_path, case, monkeypatch):
    """read_joints reads little-endian CDR raw; rosbags' reader or big endian: the same."""
    items = list(hand_messages(3, 'stamped'))
    fast = analysis.read_joints(write_bag(tmp_path / 'fast', items))
    from sma_laguerre_control.analysis import bags
    if case == 'rosbags reader':
        monkeypatch.setattr(bags, '_read_mcap_file', lambda *a: False)
        slow = analysis.read_joints(tmp_path / 'fast')
    else:  # every message deserialised
        slow = analysis.read_joints(write_bag(tmp_path / 'slow', items, little_endian=False))
    for name in JOINTS[:3]:
        for field in ('time', 'output', 'applied', 'reference', 'command_time', 'command',
                      'weights_time', 'weights'):
            np.testing.assert_array_equal(getattr(fast.joints[name], field),
                                          getattr(slow.joints[name], field), err_msg=field)
    np.testing.assert_array_equal(fast.wire_voltages, slow.wire_voltages)
    assert fast.topics == slow.topics and fast.unreadable == slow.unreadable == {}


@pytest.mark.slow
def test_analyze_prints_each_joint_then_the_hand(tmp_path, capsys):
    path = write_bag(tmp_path / 'bag', hand_messages(5, 'stamped'))
    report = tmp_path / 'hand.json'
    assert analyze.main([str(path), '--json', str(report)]) == 0
    out = capsys.readouterr().out
    assert '5 joints: thumb, index, middle, ring, little' in out.splitlines()[0]
    at = [out.index(f'joint {name}:') for name in JOINTS]
    assert at == sorted(at) and out.count('means: MO') == 5
    assert out.index('hand (5 joints, 10 steps): MO') > at[-1]
    assert 'worst joint: MO ' in out and 'missing' not in out
    payload = json.loads(report.read_text())
    assert set(payload) == {'joints', 'hand', 'energy', 'names', 'missing', 'duplicates',
                            'refused_references'}
    assert list(payload['joints']) == list(JOINTS) and payload['names'] == list(JOINTS)
    wants = expected(5)
    for name, want in zip(JOINTS, wants):
        entry = payload['joints'][name]
        assert set(entry) == {'steps', 'mean', 'unsettled', 'chatter', 'whole_run',
                              'refused_references'}
        assert entry['steps'] == [analysis.json_safe(r.as_dict()) for r in want]
        assert entry['mean'] == pytest.approx(analysis.means(want).as_dict())
    every = [r for want in wants for r in want]
    hand = payload['hand']
    assert hand['steps'] == 10 and hand['joints'] == list(JOINTS)
    assert hand['mean'] == pytest.approx(analysis.means(every).as_dict())
    # the slowest joint (the last, tau 0.22 s) settles last; the largest steps are its too
    mst = {name: analysis.means(want).MST for name, want in zip(JOINTS, wants)}
    assert hand['worst']['MST'] == {'joint': 'little', 'value': pytest.approx(max(mst.values()))}
    rms = {name: entry['whole_run']['rms_error_m'] for name, entry in payload['joints'].items()}
    assert hand['worst']['rms_error_m']['joint'] == max(rms, key=rms.get)
    # both wires of each pair driven: LEFT^2 + RIGHT^2 over 8 ohm, held from the first
    # wire_voltages message (30 ns after the first sample) to the last sample
    energy = payload['energy']
    held = (SECONDS - DT) - 30e-9
    assert energy['source'] == 'wire_voltages' and len(energy['per_wire']) == 10
    assert energy['joules'] == pytest.approx(5 * (LEFT ** 2 + RIGHT ** 2) / 8.0 * held)
    assert energy['joints']['ring'] == pytest.approx((LEFT ** 2 + RIGHT ** 2) / 8.0 * held)
    assert (f'energy: {energy["joules"]:.1f} J into the 10 wires of wire_voltages, V^2 / R, '
            'R = 8 ohm for every wire (single_wire') in out


@pytest.mark.slow
def test_energy_without_wire_voltages_is_that_of_the_efforts(tmp_path, capsys):
    path = write_bag(tmp_path / 'bag', hand_messages(3, 'received', wires=False))
    report = tmp_path / 'hand.json'
    assert analyze.main([str(path), '--json', str(report)]) == 0
    out = capsys.readouterr().out
    assert 'missing: /wire_voltages (analysed without them)' in out
    assert 'from the applied efforts of the 3 joints (no wire_voltages' in out
    energy = json.loads(report.read_text())['energy']
    periods = int(round(SECONDS / DT)) - 1
    assert energy['source'] == 'applied efforts'
    assert energy['joules'] == pytest.approx(sum(efforts(3) ** 2) / 8.0 * periods * DT)
    assert energy['joints']['index'] == pytest.approx(efforts(3)[1] ** 2 / 8.0 * periods * DT)
    # --joint: the hand's total still, the joint's own beside it
    assert analyze.main([str(path), '--joint', 'index', '--json', str(report)]) == 0
    assert json.loads(report.read_text())['energy'] == energy | {'joints': {
        'index': energy['joints']['index']}}


@pytest.mark.slow
def test_joint_option_limits_the_analysis_to_those_joints(tmp_path, capsys):
    path = write_bag(tmp_path / 'bag', hand_messages(5, 'received'))
    report = tmp_path / 'some.json'
    assert analyze.main([str(path), '--joint', 'ring', '--joint', 'index',
                         '--json', str(report)]) == 0
    out = capsys.readouterr().out
    assert 'joints analysed (--joint): index, ring' in out
    assert 'joint index:' in out and 'joint ring:' in out and 'joint thumb:' not in out
    assert 'hand (2 joints, 4 steps)' in out
    payload = json.loads(report.read_text())
    assert list(payload['joints']) == ['index', 'ring']
    assert set(payload['energy']['joints']) == {'index', 'ring'}
    assert analyze.main([str(path), '--joint', 'pinky']) == 2
    assert ('--joint pinky: not a joint of ' + str(path) + ' (its joints: thumb, index, '
            'middle, ring, little)') in one_line_error(capsys)
    # a bag of one joint: its one name
    one = write_bag(tmp_path / 'one', [
        ('/reference', 'std_msgs/msg/Float64', 0, TYPES['std_msgs/msg/Float64'](data=1e-3)),
        *(('/joint_states', 'sensor_msgs/msg/JointState', ns,
           joint_state(ns, ['wire'], [1e-3], [1.0])) for ns in range(0, 10**9, 10**6))])
    assert analyze.main([str(one), '--joint', 'wire']) == 0
    assert 'means: MO' in capsys.readouterr().out
    assert analyze.main([str(one), '--joint', 'thumb']) == 2
    assert '(its joints: wire)' in one_line_error(capsys)


@pytest.mark.slow
def test_csv_has_the_columns_of_each_joint(tmp_path):
    path = write_bag(tmp_path / 'bag', hand_messages(3, 'stamped'))
    table = tmp_path / 'hand.csv'
    assert analyze.main([str(path), '--csv', str(table)]) == 0
    rows = list(csv.reader(table.open()))
    assert rows[0] == ['time', 'stamp'] + [
        f'{name}_{column}' for name in JOINTS[:3] for column in (
            'reference', 'output', 'applied', 'command', 'c_0', 'c_1')]
    t, refs, outputs = hand_run(3)
    assert len(rows) == 1 + t.size
    first, late = rows[1], rows[1 + 2000]
    assert float(late[0]) == pytest.approx(2.0)
    for k in range(3):
        column = 2 + 6 * k
        assert float(late[column]) == refs[k, 2000]
        assert float(late[column + 1]) == outputs[k, 2000]
        assert float(late[column + 2]) == efforts(3)[k]
        assert float(late[column + 3]) == k + 1999 % 4  # the command received before
        assert (float(late[column + 4]), float(late[column + 5])) == (10.0 * k + 1, -2000.0)
        assert first[column + 3] == ''  # no command received before the first sample
    assert analyze.main([str(path), '--csv', str(table), '--joint', 'middle']) == 0
    header = next(csv.reader(table.open()))
    assert header == ['time', 'stamp', 'middle_reference', 'middle_output', 'middle_applied',
                      'middle_command', 'middle_c_0', 'middle_c_1']


@pytest.mark.slow
def test_the_figure_and_the_plots_are_written(tmp_path, capsys):
    path = write_bag(tmp_path / 'bag', hand_messages(5, 'stamped'))
    figure = tmp_path / 'hand.png'
    assert analyze.main([str(path), '--figure', str(figure)]) == 0
    out = capsys.readouterr().out
    assert f'wrote {figure} (a row per joint: output and reference, command, weights)' in out
    assert figure.stat().st_size > 50000
    assert analyze.main([str(path), '--plots', str(tmp_path / 'plots'), '--joint', 'thumb',
                         '--joint', 'little']) == 0
    assert sorted(p.name for p in (tmp_path / 'plots').iterdir()) == ['little', 'thumb']
    for name in ('thumb', 'little'):
        assert (tmp_path / 'plots' / name / 'output_reference.png').stat().st_size > 1000
        assert (tmp_path / 'plots' / name / 'weights.png').exists()
    # without weights or references: the panels say so, the figure is still written
    bare = analysis.read_joints(write_bag(tmp_path / 'bare', hand_messages(3, None,
                                                                           weights=False)))
    assert analysis.overview_joints(bare, tmp_path / 'bare.png', (-3.0, 3.0)).stat(
        ).st_size > 10000


@pytest.mark.slow
def test_references_refused_per_joint_and_subsets_by_name(tmp_path, capsys):
    """NaN, inf and 1 m set points for one joint, in a message of its own: refused, counted."""
    items = list(hand_messages(3, 'received'))
    js = 'sensor_msgs/msg/JointState'
    for value, ns in ((math.nan, 500_000_001), (math.inf, 700_000_001), (1.0, 900_000_001)):
        items.append(('/joint_references', js, ns, joint_state(ns, ['index'], [value])))
    # another order, and a joint the bag does not have: by name
    items.append(('/joint_references', js, 1, joint_state(1, ['wrist', 'middle', 'thumb'], [
        9.0, hand_run(3)[1][2, 0], hand_run(3)[1][0, 0]])))
    items.sort(key=lambda item: item[2])
    path = write_bag(tmp_path / 'bag', items)
    hand = analysis.read_joints(path)
    assert hand.refused_references == {'thumb': 0, 'index': 3, 'middle': 0}
    for k, (name, want) in enumerate(zip(JOINTS, expected(3))):
        signals = hand.joints[name]
        rows = analysis.steps(signals.time, signals.reference, signals.output)
        assert [r.as_dict() for r in rows] == [r.as_dict() for r in want], name
    assert analyze.main([str(path)]) == 0
    out = capsys.readouterr().out
    section = out[out.index('joint index:'):out.index('joint middle:')]
    assert 'references ignored: 3 not finite or outside [-0.002, 0.0055] m' in section


@pytest.mark.slow
def test_repeated_stamps_count_once(tmp_path):
    items = []
    for item in hand_messages(3, 'stamped'):
        items.append(item)
        topic, kind, ns, message = item
        if topic in ('/joint_states', '/reference_stamped') and ns % 100_000_000 == 0:
            again = joint_state(ns, JOINTS[:3], [9.0] * 3, [0.0] * 3)
            items.append((topic, kind, ns + 500_000, again))
    items.sort(key=lambda item: item[2])
    hand = analysis.read_joints(write_bag(tmp_path / 'bag', items))
    assert hand.duplicates == {'/joint_states': 40, '/reference_stamped': 40}
    for name, want in zip(JOINTS, expected(3)):
        signals = hand.joints[name]
        assert not np.any(signals.output == 9.0)
        rows = analysis.steps(signals.time, signals.reference, signals.output)
        assert [r.as_dict() for r in rows] == [r.as_dict() for r in want]


@pytest.mark.slow
def test_bad_bags_of_several_joints_give_one_line_and_exit_code_2(tmp_path, capsys):
    def weights_as(dims, width):
        for topic, kind, ns, message in hand_messages(3, 'stamped'):
            if topic == '/laguerre_weights':
                message = array(message.data[:1 + width], dims, 1)
            yield topic, kind, ns, message

    def renamed(at):
        for topic, kind, ns, message in hand_messages(3, 'stamped'):
            if topic == '/joint_states' and ns >= at:
                message.name = ['thumb', 'index', 'wrist']
            yield topic, kind, ns, message

    cases = {
        'no reference': (hand_messages(3, None),
                         'no reference for thumb, index, middle on /reference_stamped or '
                         '/joint_references: no criteria'),
        'joints renamed': (renamed(2_000_000_000),
                           'the joints of /joint_states change within the bag: thumb, index, '
                           'middle, then thumb, index, wrist (stamp 2.000 s)'),
        'weights of two joints': (
            weights_as(contract.weights_dimensions(2, 3), 6),
            'the weights layout of /laguerre_weights (dims joints 2, laguerre_weight 3; 6 '
            'weights) does not match the 3 joints of /joint_states'),
        'weights of one dimension': (
            weights_as(contract.weights_dimensions(1, 6), 6),
            'the weights layout of /laguerre_weights (dims laguerre_weight 6; 6 weights)'),
        'weights without dims': (weights_as([], 5),
                                 '(no dims; 5 weights) does not match the 3 joints'),
        'commands of two joints': (
            [(t, k, ns, array(m.data[:2], []) if t == '/joint_commands' else m)
             for t, k, ns, m in hand_messages(3, 'stamped')],
            '/joint_commands holds 2 commands a message, not one per joint (3 joints in '
            '/joint_states)'),
    }
    for name, (items, message) in cases.items():
        path = write_bag(tmp_path / name.replace(' ', '_'), items)
        assert analyze.main([str(path)]) == 2, name
        assert message in one_line_error(capsys), name
    # weights of the right layout without dims are read
    path = write_bag(tmp_path / 'nodims', weights_as([], 6))
    assert analysis.read_joints(path).joints['middle'].weights.shape == (4000, 2)


def test_wire_energy_of_known_voltages():
    time = np.arange(1001) * DT  # a run of 1 s
    # two wires: 2 V and 0 V from 0.2 s, then 1 V and 3 V from 0.6 s (received before the run
    # too: the one in force at its start counts from there)
    wire_time = np.array([-1.0, 0.2, 0.6])
    voltages = np.array([[5.0, 5.0], [2.0, 0.0], [1.0, 3.0]])
    energy = analysis.wire_energy(time, wire_time, voltages, 10.0)
    assert energy.per_wire == pytest.approx((25 * 0.2 / 10 + 4 * 0.4 / 10 + 1 * 0.4 / 10,
                                             25 * 0.2 / 10 + 9 * 0.4 / 10))
    assert energy.joules == pytest.approx(sum(energy.per_wire)) and energy.covered_s == 1.0
    # a resistance per wire; a NaN voltage leaves that wire's period out
    voltages[1, 0] = math.nan
    energy = analysis.wire_energy(time, wire_time[1:], voltages[1:], np.array([10.0, 5.0]))
    assert energy.per_wire == pytest.approx((0.1 * 0.4 / 1.0, 9 * 0.4 / 5.0))
    assert energy.skipped == 1 and energy.covered_s == pytest.approx(0.8)
    for args, message in (((time, wire_time, voltages[:2], 8.0), 'one row per wire_time'),
                          ((time, wire_time, voltages, 0.0), 'finite and > 0'),
                          ((time[:1], wire_time, voltages, 8.0), '2 samples')):
        with pytest.raises(ValueError, match=message):
            analysis.wire_energy(*args)


@pytest.mark.slow
@pytest.mark.parametrize('storage', [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
def test_damaged_bags_of_several_joints_give_0_or_one_line(tmp_path, capsys, storage):
    """Flipped bytes, zeroed blocks and cuts in a hand's bag: never a traceback."""
    import random
    import shutil
    whole = write_bag(tmp_path / 'whole', [item for item in hand_messages(3, 'stamped')
                                           if item[2] < 500_000_000], storage)
    assert analyze.main([str(whole)]) == 0
    capsys.readouterr()
    rng = random.Random(7 + storage.value)
    codes = []
    for case in range(20):
        bag = tmp_path / f'case{case}'
        shutil.copytree(whole, bag)
        target = bag / rng.choice(sorted(p.name for p in bag.iterdir()))
        data = bytearray(target.read_bytes())
        kind = rng.randrange(3)
        if kind == 0:
            for _ in range(rng.randint(1, 8)):
                data[rng.randrange(len(data))] ^= rng.randint(1, 255)
        elif kind == 1:
            start = rng.randrange(len(data))
            end = min(start + rng.randint(1, 4096), len(data))
            data[start:end] = bytes(end - start)
        else:
            del data[rng.randrange(len(data)):]
        target.write_bytes(bytes(data))
        codes.append(analyze.main([str(bag)]))
        err = capsys.readouterr().err
        assert codes[-1] in (0, 2) and 'Traceback' not in err, (case, err)
        if codes[-1] == 2:
            assert err.count('\n') == 1, (case, err)
    assert 2 in codes


def padded(raw, fill):
    """Return a JointState's CDR bytes with the padding after each name set to ``fill``."""
    data = bytearray(raw)
    at = (12 + int.from_bytes(data[12:16], 'little') + 3) & ~3  # body offset of the names
    count = int.from_bytes(data[4 + at:8 + at], 'little')
    at += 4
    for _ in range(count):
        at = (at + 3) & ~3
        at += 4 + int.from_bytes(data[4 + at:8 + at], 'little')
        while at % 4:
            data[4 + at] = fill
            at += 1
    return bytes(data)


def rclpy_joint_state(message):
    """Return the bytes rclpy makes of a rosbags JointState (the nodes' serialiser)."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    out = JointState(name=list(message.name), position=message.position.tolist(),
                     velocity=message.velocity.tolist(), effort=message.effort.tolist())
    out.header.stamp.sec = message.header.stamp.sec
    out.header.stamp.nanosec = message.header.stamp.nanosec
    return bytes(serialize_message(out))


def test_references_with_other_padding_bytes_are_read_raw_as_the_samples(tmp_path):
    """
    The padding between the names is what rclpy finds there: publishers differ in it.

    The hand's reference_stamped (the reference generator's template) and joint_states (the
    plant's) name the same joints with other padding bytes; the references are still read,
    by their stamps, not left out (which let joint_references take over, by receive time).
    """
    path = tmp_path / 'bag'
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {}
        for topic, kind, ns, message in hand_messages(3, 'stamped'):
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, kind, typestore=TYPESTORE)
            raw = bytes(TYPESTORE.serialize_cdr(message, kind))
            if kind.endswith('JointState'):  # as rclpy serialises it (which rosbags refuses)
                raw = padded(rclpy_joint_state(message),
                             0xAB if topic == '/reference_stamped' else 0x5C)
            writer.write(connections[topic], ns, raw)
    assert padded(bytes(TYPESTORE.serialize_cdr(joint_state(0, JOINTS[:3], [0.0] * 3),
                                                'sensor_msgs/msg/JointState')), 0xAB) != (
        bytes(TYPESTORE.serialize_cdr(joint_state(0, JOINTS[:3], [0.0] * 3),
                                      'sensor_msgs/msg/JointState')))  # padding there to set
    hand = analysis.read_joints(path)
    t, refs, outputs = hand_run(3)
    assert hand.unreadable == {} and hand.missing == []
    for k, name in enumerate(JOINTS[:3]):
        np.testing.assert_array_equal(hand.joints[name].reference, refs[k])
        np.testing.assert_array_equal(hand.joints[name].output, outputs[k])


@pytest.mark.slow
def test_a_hand_file_gives_each_wire_its_resistance_and_each_joint_its_model(
        tmp_path, capsys, monkeypatch):
    """--rig hand: R of each of its wires, and each joint's tuned model (config/hand.yaml's)."""
    from sma_laguerre_control.experiments import runs
    from sma_laguerre_control.scenario import load_hand
    path = write_bag(tmp_path / 'bag', hand_messages(5, 'stamped'))
    used = []
    original = analyze.model_settings

    def spy(args, order):
        used.append((args.pole_time_constant, args.static_gain, args.model_period))
        return original(args, order)
    monkeypatch.setattr(analyze, 'model_settings', spy)
    report = tmp_path / 'hand.json'
    assert analyze.main([str(path), '--rig', 'hand', '--json', str(report)]) == 0
    out = capsys.readouterr().out
    tuning = runs.tuned_hand(load_hand('hand'))
    assert used == [(tuning.joint_settings(name)['laguerre_time_constant'],
                     tuning.joint_settings(name)['static_gain'], tuning.model_period)
                    for name in JOINTS]
    assert len(set(used)) == 5  # every finger its own
    circuits = [w.resistance_martensite + w.lead_resistance
                for w in load_hand('hand').wire_parameters]
    energy = json.loads(report.read_text())['energy']
    held = (SECONDS - DT) - 30e-9
    assert energy['per_wire'] == pytest.approx(
        [v ** 2 / r * held for v, r in zip([LEFT, RIGHT] * 5, circuits)])
    assert 'R of each wire of hand' in out
    # a model option given wins over the hand's
    used.clear()
    assert analyze.main([str(path), '--rig', 'hand', '--pole-time-constant', '3.0']) == 0
    assert {u[0] for u in used} == {3.0}
