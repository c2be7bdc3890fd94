"""analyze reads bags from several writers and storages, and refuses broken ones clearly."""

import json
import math

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from sma_laguerre_control import analysis
from sma_laguerre_control.cli import analyze

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
DT = 1e-3


def signals(seconds=8.0):
    """Return a known run: steps to 2 mm at 0 s, to 1 mm at 4 s, first order, tau 0.5 s."""
    t = np.arange(int(seconds / DT)) * DT
    reference = np.where(t < 4.0, 2e-3, 1e-3)
    y = np.where(t < 4.0, 2e-3 * (1 - np.exp(-t / 0.5)),
                 1e-3 + (2e-3 * (1 - np.exp(-8.0)) - 1e-3) * np.exp(-(t - 4.0) / 0.5))
    return t, reference, y


def joint_state(ns, value, name='wire'):
    """Return a JointState stamped ns with position [value], as the nodes publish it."""
    types = TYPESTORE.types
    sec, nanosec = divmod(ns, 1_000_000_000)
    stamp = types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec)
    return types['sensor_msgs/msg/JointState'](
        header=types['std_msgs/msg/Header'](stamp=stamp, frame_id=''), name=[name],
        position=np.array([value]), velocity=np.array([0.0]), effort=np.array([1.0]))


def messages():
    """Yield (topic, type, time ns, message) of the known run, as the nodes publish them."""
    Float64 = TYPESTORE.types['std_msgs/msg/Float64']
    t, reference, y = signals()
    yield '/reference', 'std_msgs/msg/Float64', 0, Float64(data=float(reference[0]))
    for k in range(t.size):
        ns = int(round(t[k] * 1e9))
        if k and reference[k] != reference[k - 1]:
            yield '/reference', 'std_msgs/msg/Float64', ns, Float64(data=float(reference[k]))
        yield '/joint_states', 'sensor_msgs/msg/JointState', ns, joint_state(ns, y[k])


def write_rosbags(path, storage):
    with Writer(path, version=9, storage_plugin=storage) as writer:
        connections = {}
        for topic, kind, ns, message in messages():
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, kind, typestore=TYPESTORE)
            writer.write(connections[topic], ns,
                         TYPESTORE.serialize_cdr(message, kind))


def write_mcap_ros2(path):
    """Write a single .mcap file with the independent mcap-ros2-support writer."""
    from mcap_ros2.writer import Writer as McapWriter
    with open(path, 'wb') as stream:
        writer = McapWriter(stream)
        schemas = {}
        for topic, kind, ns, message in messages():
            if kind not in schemas:
                text, _ = TYPESTORE.generate_msgdef(kind, ros_version=2)
                schemas[kind] = writer.register_msgdef(kind, text)
            if kind == 'std_msgs/msg/Float64':
                body = {'data': message.data}
            else:
                body = {'header': {'stamp': {'sec': message.header.stamp.sec,
                                             'nanosec': message.header.stamp.nanosec},
                                   'frame_id': ''},
                        'name': ['wire'], 'position': [float(message.position[0])],
                        'velocity': [0.0], 'effort': [1.0]}
            writer.write_message(topic, schemas[kind], body, log_time=ns, publish_time=ns)
        writer.finish()


def expected():
    t, reference, y = signals()
    return analysis.steps(t, reference, y)


@pytest.mark.parametrize('storage', [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
def test_bags_written_by_rosbags_analyse_to_the_known_answer(tmp_path, storage):
    write_rosbags(tmp_path / 'bag', storage)
    bag = analysis.read_bag(tmp_path / 'bag')
    assert bag.missing == ['/voltage_command', '/laguerre_weights']
    rows = analysis.steps(bag.time, bag.reference, bag.output)
    assert [r.as_dict() for r in rows] == [r.as_dict() for r in expected()]


def test_single_mcap_file_from_another_writer(tmp_path):
    write_mcap_ros2(tmp_path / 'recorded.mcap')
    bag = analysis.read_bag(tmp_path / 'recorded.mcap')
    rows = analysis.steps(bag.time, bag.reference, bag.output)
    for got, want in zip(rows, expected()):
        assert got.as_dict() == pytest.approx(want.as_dict())


@pytest.mark.parametrize('case', ['in order', 'log times out of order', 'one file'])
def test_the_fast_mcap_reading_gives_what_rosbags_reader_gives(tmp_path, case, monkeypatch):
    """read_bag streams a one-file mcap bag itself; the same signals as rosbags' reader."""
    if case == 'one file':
        write_mcap_ros2(tmp_path / 'recorded.mcap')
        path = tmp_path / 'recorded.mcap'
    else:
        items = list(messages())
        if case == 'log times out of order':  # then rosbags reads it (its heap sorts them)
            items[10], items[11] = items[11], items[10]
        path = tmp_path / 'bag'
        write_bag(path, items)
    from sma_laguerre_control.analysis import bags
    taken = []
    fast_reader = bags._read_mcap_file
    monkeypatch.setattr(bags, '_read_mcap_file', lambda *a: taken.append(fast_reader(*a))
                        or taken[-1])
    fast = analysis.read_bag(path)
    assert taken == [case != 'log times out of order']
    monkeypatch.setattr(bags, '_read_mcap_file', lambda *a: False)  # rosbags' reader only
    slow = analysis.read_bag(path)
    for name in ('time', 'output', 'applied', 'reference'):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name), err_msg=name)
    assert fast.topics == slow.topics and fast.missing == slow.missing


@pytest.mark.slow
def test_analyze_prints_writes_json_and_plots(tmp_path, capsys):
    write_rosbags(tmp_path / 'bag', StoragePlugin.MCAP)
    code = analyze.main([str(tmp_path / 'bag'), '--json', str(tmp_path / 'c.json'),
                         '--plots', str(tmp_path / 'plots'), '--figure', str(tmp_path / 'f.png')])
    assert code == 0
    out = capsys.readouterr().out
    assert 'missing: /voltage_command, /laguerre_weights' in out and 'means: MO' in out
    # 1 V over 7999 periods of 1 ms on rig A's 8 ohm (wire 6.6, leads 1.4)
    assert 'energy: 1.0 J from the applied voltage, V^2 / R, R = 8 ohm' in out
    assert out.index('means: MO') < out.index(f'wrote {tmp_path / "f.png"}')
    report = json.loads((tmp_path / 'c.json').read_text())
    assert set(report) == {'steps', 'mean', 'chatter', 'whole_run', 'missing', 'duplicates',
                           'refused_references', 'energy'}
    assert report['energy']['joules'] == pytest.approx(7999 * 1e-3 / 8.0)
    assert report['energy']['source'] == 'rig resistance'
    assert report['energy']['rig'].endswith('single_wire.yaml')
    assert (tmp_path / 'f.png').stat().st_size > 1000
    assert set(report['whole_run']) == {'rms_error_m', 'peak_error_m', 'iae_m_s',
                                        'saturated_share'}
    assert set(report['mean']) == {'MO', 'MST', 'MSSE', 'MOS'}
    assert set(report['steps'][0]) == {'start_s', 'reference', 'overshoot_pct',
                                       'settling_time_s', 'steady_state_error_pct',
                                       'oscillation_pct', 'settled'}
    assert (tmp_path / 'plots' / 'output_reference.png').stat().st_size > 1000


def test_truncated_and_missing_bags_give_a_clear_error(tmp_path, capsys):
    write_mcap_ros2(tmp_path / 'whole.mcap')
    data = (tmp_path / 'whole.mcap').read_bytes()
    (tmp_path / 'cut.mcap').write_bytes(data[:len(data) // 2])
    with pytest.raises(analysis.BagError, match='truncated or corrupt'):
        analysis.read_bag(tmp_path / 'cut.mcap')
    assert analyze.main([str(tmp_path / 'cut.mcap')]) == 2
    assert 'analyze:' in capsys.readouterr().err
    with pytest.raises(analysis.BagError, match='no such bag'):
        analysis.read_bag(tmp_path / 'none')
    write_rosbags(tmp_path / 'bag', StoragePlugin.MCAP)
    with pytest.raises(analysis.BagError, match='no measurement topic /robot/joint_states'):
        analysis.read_bag(tmp_path / 'bag', namespace='robot')


def test_reference_stamped_names_the_sample_a_late_float64_does_not(tmp_path):
    """With reference_stamped in the bag, the reference per sample does not depend on receipt."""
    Float64 = TYPESTORE.types['std_msgs/msg/Float64']
    t, reference, y = signals(2.0)
    reference = np.where(t < 1.0, 2e-3, 1e-3)
    late = int(round(2.5 * DT * 1e9))  # the Float64 change is received 2.5 samples late
    for stamped in (False, True):
        path = tmp_path / f'bag{stamped}'
        with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            kinds = {'/reference': 'std_msgs/msg/Float64',
                     '/joint_states': 'sensor_msgs/msg/JointState',
                     '/reference_stamped': 'sensor_msgs/msg/JointState'}
            connections = {topic: writer.add_connection(topic, kind, typestore=TYPESTORE)
                           for topic, kind in kinds.items() if stamped or 'stamped' not in topic}

            def write(topic, ns, message):
                writer.write(connections[topic], ns,
                             TYPESTORE.serialize_cdr(message, kinds[topic]))

            write('/reference', 0, Float64(data=2e-3))
            for k in range(t.size):
                ns = int(round(t[k] * 1e9))
                if stamped and k + 1 < t.size:  # sent on sample k, for sample k + 1
                    write('/reference_stamped', ns,
                          joint_state(ns + int(round(DT * 1e9)), float(reference[k + 1]),
                                      'reference'))
                if k == 1000:
                    write('/reference', ns + late, Float64(data=1e-3))
                write('/joint_states', ns, joint_state(ns, float(y[k])))
        bag = analysis.read_bag(path)
        first_low = int(np.flatnonzero(bag.reference == 1e-3)[0])
        assert first_low == (1000 if stamped else 1003), stamped


def write_bag(path, items, storage=StoragePlugin.MCAP):
    """Write (topic, type, receive ns, message) items as a closed bag."""
    with Writer(path, version=9, storage_plugin=storage) as writer:
        connections = {}
        for topic, kind, ns, message in items:
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, kind, typestore=TYPESTORE)
            writer.write(connections[topic], ns, TYPESTORE.serialize_cdr(message, kind))


def test_the_raw_fast_path_reads_what_deserialising_reads_and_skips_the_damaged(tmp_path):
    """
    read_bag reads little-endian CDR raw (contract's readers), anything else deserialised.

    The same run written little endian (the raw path) and big endian (rosbags deserialises
    every message) gives the same signals to the bit; messages with no position, or cut
    short, are skipped and counted unreadable on either path; a NaN position (which the raw
    path hands to the deserialiser) is kept as NaN.
    """
    types = TYPESTORE.types
    Float64 = types['std_msgs/msg/Float64']
    layout = types['std_msgs/msg/MultiArrayLayout'](dim=[
        types['std_msgs/msg/MultiArrayDimension'](label='laguerre_weight', size=2, stride=2)],
        data_offset=1)
    t, reference, y = signals(1.0)
    items = [('/reference', 'std_msgs/msg/Float64', 0, Float64(data=2e-3))]
    for k in range(t.size):
        ns = int(round(t[k] * 1e9))
        position = math.nan if k == 500 else float(y[k])
        items += [
            ('/joint_states', 'sensor_msgs/msg/JointState', ns, joint_state(ns, position)),
            ('/voltage_command', 'std_msgs/msg/Float64', ns, Float64(data=0.001 * k)),
            ('/laguerre_weights', 'std_msgs/msg/Float64MultiArray', ns,
             types['std_msgs/msg/Float64MultiArray'](layout=layout, data=np.array(
                 [t[k], 0.5 * k, -1.0]))),
        ]
    read = {}
    for little in (True, False):
        path = tmp_path / f'bag_{little}'
        with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            connections = {}
            for topic, kind, ns, message in items:
                if topic not in connections:
                    connections[topic] = writer.add_connection(topic, kind, typestore=TYPESTORE)
                writer.write(connections[topic], ns, TYPESTORE.serialize_cdr(
                    message, kind, little_endian=little))
            data = bytes(TYPESTORE.serialize_cdr(joint_state(10**9, 1e-3), 'sensor_msgs/msg/'
                                                 'JointState', little_endian=little))
            empty = joint_state(2 * 10**9, 0.0)
            empty.position = np.array([])
            writer.write(connections['/joint_states'], 10**9, data[:-9])  # cut short
            writer.write(connections['/joint_states'], 2 * 10**9, TYPESTORE.serialize_cdr(
                empty, 'sensor_msgs/msg/JointState', little_endian=little))  # no position
        read[little] = analysis.read_bag(path)
    fast, slow = read[True], read[False]
    assert fast.unreadable == slow.unreadable == {'/joint_states': 2}
    assert fast.time.size == t.size and math.isnan(fast.output[500])
    for name in ('time', 'output', 'applied', 'reference', 'command_time', 'command',
                 'weights_time', 'weights'):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name), err_msg=name)
    np.testing.assert_array_equal(fast.weights[:, 0], 0.5 * np.arange(t.size))


def one_line_error(capsys):
    """Return the stderr of a command, checked to be one line naming the command."""
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and err.startswith('analyze: ') and 'Traceback' not in err, err
    return err


def test_repeated_samples_count_once(tmp_path, capsys):
    """A lockstep plant's re-publication (same stamp) twice in the bag: the first one counts."""
    Float64MultiArray = TYPESTORE.types['std_msgs/msg/Float64MultiArray']
    layout = TYPESTORE.types['std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=1)

    def weights(seconds, value):
        return Float64MultiArray(layout=layout, data=np.array([seconds, value, 2.0]))

    items = []
    for topic, kind, ns, message in messages():
        items.append((topic, kind, ns, message))
        if topic == '/joint_states':
            seconds = ns * 1e-9
            items.append(('/laguerre_weights', 'std_msgs/msg/Float64MultiArray', ns + 10,
                          weights(seconds, 1.0)))
            if ns % 100_000_000 == 0:  # every 100th sample again, 0.5 ms later, then weights
                items.append((topic, kind, ns + 500_000, joint_state(ns, 9.0)))
                items.append(('/laguerre_weights', 'std_msgs/msg/Float64MultiArray',
                              ns + 500_010, weights(seconds, 5.0)))
    write_bag(tmp_path / 'bag', items)
    bag = analysis.read_bag(tmp_path / 'bag')
    assert bag.duplicates == {'/joint_states': 80, '/laguerre_weights': 80}
    assert bag.time.size == 8000 and not np.any(bag.output == 9.0)
    assert bag.weights.shape == (8000, 2) and not np.any(bag.weights[:, 0] == 5.0)
    rows = analysis.steps(bag.time, bag.reference, bag.output)
    assert [r.as_dict() for r in rows] == [r.as_dict() for r in expected()]
    assert analyze.main([str(tmp_path / 'bag'), '--json', str(tmp_path / 'c.json')]) == 0
    assert ('repeated samples dropped (the first of each stamp kept): /joint_states 80, '
            '/laguerre_weights 80') in capsys.readouterr().out
    assert json.loads((tmp_path / 'c.json').read_text())['duplicates'] == bag.duplicates


def test_repeated_stamped_references_count_once(tmp_path):
    t, reference, y = signals(1.0)
    items = []
    for k in range(t.size):
        ns = int(round(t[k] * 1e9))
        level = 2e-3 if k < 500 else 1e-3
        for value in ((level, 3e-3) if k in (500, 700) else (level,)):  # a repeat, another value
            items.append(('/reference_stamped', 'sensor_msgs/msg/JointState', ns,
                          joint_state(ns, value, 'reference')))
        items.append(('/joint_states', 'sensor_msgs/msg/JointState', ns, joint_state(ns, y[k])))
    write_bag(tmp_path / 'bag', items)
    bag = analysis.read_bag(tmp_path / 'bag')
    assert bag.duplicates == {'/reference_stamped': 2}
    assert np.array_equal(bag.reference, np.where(np.arange(t.size) < 500, 2e-3, 1e-3))


def test_refused_references_are_ignored_as_the_controller_ignores_them(tmp_path, capsys):
    """NaN, inf, -1 and 1e9 m between the protocol's references: the same criteria as without."""
    Float64 = TYPESTORE.types['std_msgs/msg/Float64']
    items = []
    for topic, kind, ns, message in messages():
        items.append((topic, kind, ns, message))
        if topic == '/joint_states' and ns in (1_000_000_000, 2_000_000_000, 5_000_000_000,
                                               6_000_000_000):
            bad = {1: math.nan, 2: math.inf, 5: -1.0, 6: 1e9}[ns // 1_000_000_000]
            items.append(('/reference', 'std_msgs/msg/Float64', ns + 1, Float64(data=bad)))
    write_bag(tmp_path / 'bag', items)
    bag = analysis.read_bag(tmp_path / 'bag')
    assert bag.refused_references == 4
    rows = analysis.steps(bag.time, bag.reference, bag.output)
    assert [r.as_dict() for r in rows] == [r.as_dict() for r in expected()]
    assert analyze.main([str(tmp_path / 'bag')]) == 0
    out = capsys.readouterr().out
    assert 'references ignored: 4 not finite or outside [-0.002, 0.0055] m' in out
    assert 'means: MO' in out
    # A narrower band given: the 2 mm step is refused too, the 1 mm one stays.
    assert analyze.main([str(tmp_path / 'bag'), '--reference-range', '0', '0.0015']) == 0
    assert 'references ignored: 5' in capsys.readouterr().out
    # Nothing accepted: no criteria, one line.
    assert analyze.main([str(tmp_path / 'bag'), '--reference-range', '0.1', '0.2']) == 2
    assert 'no accepted reference on /reference (6 refused): no criteria' in \
        one_line_error(capsys)


def test_the_default_reference_range_is_the_widest_of_the_configs():
    import yaml
    from sma_laguerre_control.nodes.graph import Graph
    rigs = ('single_wire', 'antagonistic')
    files = [yaml.safe_load(Graph.config(rig).read_text()) for rig in rigs]
    bands = [file['/**/controller']['ros__parameters'] for file in files]
    assert analysis.REFERENCE_RANGE == (min(b['reference_min'] for b in bands),
                                        max(b['reference_max'] for b in bands))


def test_unclosed_bag_asks_for_reindex_then_analyses(tmp_path, capsys):
    write_rosbags(tmp_path / 'bag', StoragePlugin.SQLITE3)
    (tmp_path / 'bag' / 'metadata.yaml').unlink()
    assert analyze.main([str(tmp_path / 'bag')]) == 2
    err = one_line_error(capsys)
    assert 'no metadata.yaml' in err and f'run `sma-reindex {tmp_path / "bag"}`' in err
    assert sorted(p.name for p in (tmp_path / 'bag').iterdir()) == ['bag.db3']  # untouched
    from sma_laguerre_control.cli import reindex
    assert reindex.main([str(tmp_path / 'bag')]) == 0
    bag = analysis.read_bag(tmp_path / 'bag')
    rows = analysis.steps(bag.time, bag.reference, bag.output)
    assert [r.as_dict() for r in rows] == [r.as_dict() for r in expected()]


def test_bags_without_criteria_give_one_line_and_exit_code_2(tmp_path, capsys):
    Float64 = TYPESTORE.types['std_msgs/msg/Float64']
    String = TYPESTORE.types['std_msgs/msg/String']
    only_measurement = [m for m in messages() if m[0] == '/joint_states']
    cases = {
        'no reference': (only_measurement, 'no reference topic /reference: no criteria'),
        'one sample': (only_measurement[:1] + [('/reference', 'std_msgs/msg/Float64', 0,
                                                Float64(data=1e-3))],
                       '1 sample: too few for criteria'),
        'another package': ([('/chatter', 'std_msgs/msg/String', 5, String(data='hi')),
                             ('/odom_x', 'std_msgs/msg/Float64', 6, Float64(data=1.0))],
                            'no measurement topic /joint_states (topics: /chatter, /odom_x)'),
        'wrong type': ([('/joint_states', 'std_msgs/msg/Float64', 6, Float64(data=1.0))],
                       '/joint_states is std_msgs/msg/Float64, not sensor_msgs/msg/JointState'),
        'empty': ([], 'no measurement topic /joint_states (topics: none)'),
    }
    for name, (items, message) in cases.items():
        path = tmp_path / name.replace(' ', '_')
        write_bag(path, items)
        assert analyze.main([str(path)]) == 2, name
        assert message in one_line_error(capsys), name
    # a bag whose joint_states topic exists with no message
    with Writer(tmp_path / 'silent', version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        writer.add_connection('/joint_states', 'sensor_msgs/msg/JointState', typestore=TYPESTORE)
    assert analyze.main([str(tmp_path / 'silent')]) == 2
    assert 'the measurement topic /joint_states is empty' in one_line_error(capsys)
    # not a bag at all
    (tmp_path / 'folder').mkdir()
    assert analyze.main([str(tmp_path / 'folder')]) == 2
    assert 'not a bag (no metadata.yaml, no .mcap or .db3 file)' in one_line_error(capsys)


def test_bad_arguments_and_unwritable_outputs_give_one_line(tmp_path, capsys):
    write_rosbags(tmp_path / 'bag', StoragePlugin.MCAP)
    bag = str(tmp_path / 'bag')
    for argv, message in (
            ([bag, '--smoothing', 'nan'], "argument --smoothing: 'nan' is not a finite number"),
            ([bag, '--band', '0'], "argument --band: '0' is not > 0"),
            ([bag, '--limits', '3', '0'], 'argument --limits: LOW must be below HIGH'),
            ([bag, '--reference-range', '1'], 'argument --reference-range: expected 2'),
            ([bag, '--profile', 'fast'], 'argument --profile: invalid choice'),
            ([], 'the following arguments are required: bag'),
            ([bag, '--json', str(tmp_path / 'none' / 'c.json')], 'No such file or directory')):
        assert analyze.main(argv) == 2, argv
        assert message in one_line_error(capsys), argv


def epoch_run(shift):
    """Return the known run's bag items with every stamp and receive time shifted by ns."""
    Float64 = TYPESTORE.types['std_msgs/msg/Float64']
    Array = TYPESTORE.types['std_msgs/msg/Float64MultiArray']
    layout = TYPESTORE.types['std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=1)
    t, reference, y = signals()
    items = [('/reference', 'std_msgs/msg/Float64', shift, Float64(data=float(reference[0])))]
    for k in range(t.size):
        ns = int(round(t[k] * 1e9)) + shift
        if k and reference[k] != reference[k - 1]:
            items.append(('/reference', 'std_msgs/msg/Float64', ns,
                          Float64(data=float(reference[k]))))
        items.append(('/joint_states', 'sensor_msgs/msg/JointState', ns,
                      joint_state(ns, y[k])))
        if k % 2 == 0:  # weights for every other sample, a command after every sample
            items.append(('/laguerre_weights', 'std_msgs/msg/Float64MultiArray', ns + 10,
                          Array(layout=layout, data=np.array([ns * 1e-9, k, -k]))))
        items.append(('/voltage_command', 'std_msgs/msg/Float64', ns + 20,
                      Float64(data=float(k % 4))))
    return items


@pytest.mark.slow
def test_a_realtime_bag_is_analysed_in_time_from_its_first_sample(tmp_path, capsys):
    """Stamps of wall-clock time (2026): the same steps, starts and figures as from 0 s."""
    results = {}
    for name, shift in (('zero', 0), ('epoch', 1_797_227_633_440_000_000)):
        write_bag(tmp_path / name, epoch_run(shift))
        out = tmp_path / f'{name}.json'
        assert analyze.main([str(tmp_path / name), '--json', str(out)]) == 0
        results[name] = json.loads(out.read_text())
    printed = capsys.readouterr().out
    assert '1797227633' not in printed.split('step  start s')[-1]  # no epoch in the table
    # equal to float seconds' resolution at 1.8e9 s (0.2 us), far below a sample period
    for ours, theirs in zip(results['epoch']['steps'], results['zero']['steps']):
        assert ours == pytest.approx(theirs, abs=1e-6)
    assert [s['start_s'] for s in results['epoch']['steps']] == pytest.approx([0.0, 4.0])
    assert results['zero']['whole_run'] == pytest.approx(results['epoch']['whole_run'])


def test_csv_holds_the_signals_aligned_per_sample(tmp_path):
    write_bag(tmp_path / 'bag', epoch_run(1_000_000_000_000))
    csv_path = tmp_path / 'signals.csv'
    assert analyze.main([str(tmp_path / 'bag'), '--csv', str(csv_path)]) == 0
    import csv
    rows = list(csv.reader(csv_path.open()))
    assert rows[0] == ['time', 'stamp', 'reference', 'output', 'applied', 'command', 'c_0',
                       'c_1']
    t, reference, y = signals()
    assert len(rows) == 1 + t.size
    first, second, late = rows[1], rows[2], rows[1 + 4001]
    assert float(first[0]) == 0.0 and float(first[1]) == pytest.approx(1000.0)
    assert float(late[0]) == pytest.approx(4.001) and float(late[2]) == 1e-3
    assert float(late[3]) == y[4001] and float(late[4]) == 1.0
    assert first[5] == ''  # no command received before the first sample's stamp
    assert float(second[5]) == 0.0 and float(late[5]) == float(4000 % 4)  # the one before
    assert (float(first[6]), float(first[7])) == (0.0, -0.0)
    assert second[6] == second[7] == ''  # no weights for an odd sample
    assert float(rows[1 + 4000][6]) == 4000.0


def test_whole_run_figures_of_a_known_run():
    whole = analysis.whole_run(np.array([0.0, 1.0, 2.0, 3.0]), np.ones(4),
                               np.array([0.0, 1.0, 1.0, 3.0]), np.array([0.0, 1.5, 3.0, 3.0]),
                               0.0, 3.0)
    assert whole.rms_error_m == pytest.approx(math.sqrt(1.25))
    assert whole.peak_error_m == 2.0
    assert whole.iae_m_s == pytest.approx(0.5 + 0.0 + 1.0)  # trapezoids
    assert whole.saturated_share == 0.75
    with pytest.raises(ValueError, match='equal length'):
        analysis.whole_run(np.zeros(3), np.zeros(3), np.zeros(2), np.zeros(3), 0.0, 3.0)


def test_energy_of_a_known_run():
    # 2 V on 10 ohm for 3 s: 0.4 W, 1.2 J; the first sample's effort is before the run
    time = np.arange(3001) * DT
    applied = np.full(time.size, 2.0)
    applied[0] = 100.0
    energy = analysis.electrical_energy(time, applied, 10.0)
    assert energy.joules == pytest.approx(1.2)
    assert (energy.source, energy.measured_share, energy.skipped) == ('rig resistance', 0.0, 0)
    # the sign does not matter (rig B's effort is right - left); a gap's period is left out
    applied[1::2] = -2.0
    applied[1000] = math.nan
    energy = analysis.electrical_energy(time, applied, 10.0)
    assert energy.joules == pytest.approx(1.2 - 0.4 * DT) and energy.skipped == 1
    # a measured wire resistance (V / I - R_lead) gives V I: 8.6 + 1.4 ohm is 10 ohm again
    applied = np.full(time.size, 2.0)
    energy = analysis.electrical_energy(time, applied, 20.0, np.full(time.size, 8.6), 1.4)
    assert energy.joules == pytest.approx(1.2) and energy.source == 'measured current'
    assert energy.measured_share == 1.0
    # measured in the first half only: the rest at the rig's 20 ohm, 0.2 W
    sensed = np.full(time.size, math.nan)
    sensed[:1501] = 8.6  # periods 1 .. 1500
    energy = analysis.electrical_energy(time, applied, 20.0, sensed, 1.4)
    assert energy.joules == pytest.approx(0.4 * 1.5 + 0.2 * 1.5)
    assert energy.source == 'mixed' and energy.measured_share == pytest.approx(0.5)
    # no measurement while no voltage is applied (no current): still all measured
    applied[:1501] = 0.0  # periods 1 .. 1500 at 0 V, 1501 .. 3000 at 2 V
    sensed = np.full(time.size, 8.6)
    sensed[:1501] = math.nan
    energy = analysis.electrical_energy(time, applied, 20.0, sensed, 1.4)
    assert energy.source == 'measured current' and energy.joules == pytest.approx(0.4 * 1.5)
    for args, message in (((time, applied, 0.0), 'resistance must be finite and > 0'),
                          ((time, applied, math.inf), 'resistance must be finite and > 0'),
                          ((time, applied[:5], 8.0), 'equal length'),
                          ((time, applied, 8.0, sensed[:5]), 'one value per sample'),
                          ((time, applied, 8.0, sensed, -1.0), 'lead resistance')):
        with pytest.raises(ValueError, match=message):
            analysis.electrical_energy(*args)


def self_sensing(ns, resistance):
    """Return a self_sensing JointState as the plant publishes it: effort = R."""
    message = joint_state(ns, 0.002)
    message.effort = np.array([resistance])
    return message


def test_energy_from_the_measured_current_of_self_sensing(tmp_path, capsys):
    items = []
    for topic, kind, ns, message in messages():  # joint_states effort: 1 V
        items.append((topic, kind, ns, message))
        if topic == '/joint_states' and ns < 4_000_000_000:  # measured for 4 s of 8
            items.append(('/self_sensing', kind, ns + 5, self_sensing(ns, 3.6)))
    write_bag(tmp_path / 'bag', items)
    bag = analysis.read_bag(tmp_path / 'bag')
    assert bag.wire_resistance is not None
    assert np.all(bag.wire_resistance[:4000] == 3.6)
    assert np.all(np.isnan(bag.wire_resistance[4000:]))
    out = tmp_path / 'c.json'
    assert analyze.main([str(tmp_path / 'bag'), '--json', str(out)]) == 0
    energy = json.loads(out.read_text())['energy']
    # 3.6 + 1.4 = 5 ohm for periods 1..3999, then rig A's 8 ohm for 4000..7999
    assert energy['joules'] == pytest.approx(3999 * 1e-3 / 5.0 + 4000 * 1e-3 / 8.0)
    assert energy['source'] == 'mixed'
    assert 'V I where self_sensing measured it (50.0 % of the powered periods)' in (
        capsys.readouterr().out)
    # without the topic: no resistance in the signals, the rig's
    write_rosbags(tmp_path / 'plain', StoragePlugin.MCAP)
    assert analysis.read_bag(tmp_path / 'plain').wire_resistance is None


def test_the_rig_of_the_energy_is_checked(tmp_path, capsys):
    write_rosbags(tmp_path / 'bag', StoragePlugin.MCAP)
    bag = str(tmp_path / 'bag')
    (tmp_path / 'foreign.yaml').write_text('kind: spring\n')
    for rig, message in (('nope', 'sim/rigs/nope.yaml: cannot read: No such file'),
                         (str(tmp_path / 'none.yaml'), 'none.yaml: cannot read'),
                         (str(tmp_path / 'foreign.yaml'), 'kind must be one of')):
        assert analyze.main([bag, '--rig', rig]) == 2
        err = one_line_error(capsys)
        assert err.startswith('analyze: --rig: ') and message in err, err
    assert analyze.main([bag, '--rig', 'antagonistic']) == 0  # rig B's wires: 8 ohm too
    assert 'R = 8 ohm (antagonistic: the cold wire 6.6 plus 1.4 of leads)' in (
        capsys.readouterr().out)


@pytest.mark.slow
def test_the_figure_has_the_sign_condition_of_the_weights(tmp_path, capsys):
    write_bag(tmp_path / 'bag', epoch_run(0))  # weights [k, -k]: N = 2
    figure = tmp_path / 'run.png'
    assert analyze.main([str(tmp_path / 'bag'), '--figure', str(figure),
                         '--static-gain', '0.00054']) == 0
    captured = capsys.readouterr()
    assert f'wrote {figure} (output and reference, command, weights, sign condition 45)' in (
        captured.out)
    assert 'no sign condition' not in captured.err and figure.stat().st_size > 10000
    args = analyze.parse_args([str(tmp_path / 'bag'), '--static-gain', '0.00054'])
    assert analyze.model_settings(args, 2).static_gain == 0.00054
