"""analyze reads bags from several writers and storages, and refuses broken ones clearly."""

import json

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from sma_laguerre_control import analysis, analyze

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


def test_analyze_prints_writes_json_and_plots(tmp_path, capsys):
    write_rosbags(tmp_path / 'bag', StoragePlugin.MCAP)
    code = analyze.main([str(tmp_path / 'bag'), '--json', str(tmp_path / 'c.json'),
                         '--plots', str(tmp_path / 'plots')])
    assert code == 0
    out = capsys.readouterr().out
    assert 'missing: /voltage_command, /laguerre_weights' in out and 'means: MO' in out
    report = json.loads((tmp_path / 'c.json').read_text())
    assert set(report) == {'steps', 'mean', 'chatter', 'missing'}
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
