"""
Crash-safe bags: the recorder's flushes, ``reindex``, the progress topic, a real SIGKILL.

The unit tests write bags with rosbags (and the independent mcap writer), cut them where a
crash could, and check that ``reindex`` recovers exactly what reached the file; the ROS tests
run the recorder as a process of its own and kill it.
"""

import os
import random
import shutil
import signal
import tempfile
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from ros_probe import call, probe
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from sma_laguerre_control import analysis
from sma_laguerre_control.cli import reindex
from sma_laguerre_control.nodes.graph import Graph
from sma_laguerre_control.nodes.recorder import (
    DISCOVERY_QUIET, flush_storage, header_stamp, HISTORY_DEPTH, Syncer)
from std_msgs.msg import Header

pytestmark = pytest.mark.integration
"""Real SIGKILLs of the recorder and bags cut at many offsets: tens of seconds."""

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
JOINT_STATE = 'sensor_msgs/msg/JointState'
RELIABLE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def cdr(k):
    """Return the CDR bytes of the k-th sample (stamp k ms, position k um)."""
    types = TYPESTORE.types
    sec, nanosec = divmod(k * 1_000_000, 1_000_000_000)
    message = types[JOINT_STATE](
        header=types['std_msgs/msg/Header'](
            stamp=types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec), frame_id=''),
        name=['wire'], position=np.array([k * 1e-6]), velocity=np.array([0.0]),
        effort=np.array([1.0]))
    return bytes(TYPESTORE.serialize_cdr(message, JOINT_STATE))


def contents(bag):
    """Return [(topic, timestamp, data)] of a bag, in order, with rosbags."""
    with AnyReader([bag]) as reader:
        return [(c.topic, stamp, bytes(data)) for c, stamp, data in reader.messages()]


def measurement_stamps(bag):
    """Return the header stamps (ns) of a bag's joint_states, in order."""
    with AnyReader([bag]) as reader:
        connections = [c for c in reader.connections if c.topic == '/joint_states']
        return [nanoseconds(reader.deserialize(data, c.msgtype).header.stamp)
                for c, _, data in reader.messages(connections=connections)]


def storage_file(bag):
    return next(p for p in bag.iterdir() if p.suffix in ('.mcap', '.db3'))


def snapshot(bag, target):
    """Copy a bag directory while its writer is open: what a SIGKILL now would leave."""
    shutil.copytree(bag, target)
    for path in target.iterdir():  # the storage file is named after the directory
        if path.name.startswith(bag.name):
            path.rename(target / (target.name + path.name[len(bag.name):]))
    return target


def test_header_stamp_reads_the_raw_cdr_of_both_byte_orders():
    types = TYPESTORE.types
    stamp = types['builtin_interfaces/msg/Time'](sec=12345, nanosec=678_901_234)
    message = types[JOINT_STATE](
        header=types['std_msgs/msg/Header'](stamp=stamp, frame_id='wire'), name=[],
        position=np.array([]), velocity=np.array([]), effort=np.array([]))
    for little in (True, False):
        data = TYPESTORE.serialize_cdr(message, JOINT_STATE, little_endian=little)
        assert header_stamp(bytes(data)) == (12345, 678_901_234)
    assert header_stamp(b'\x00\x01\x00\x00\x01') is None  # too short
    assert header_stamp(b'\x00\x03' + bytes(10)) is None  # not plain CDR


@pytest.mark.parametrize('storage', [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
def test_rosbags_buffers_and_flush_storage_puts_the_messages_in_the_file(tmp_path, storage):
    """
    What a SIGKILL leaves, before and after flush_storage (which reaches into rosbags).

    If a rosbags release renames what flush_storage uses, this fails with AttributeError; if
    one writes through by itself, the first assertion fails: then flush_storage can go.
    """
    bag = tmp_path / 'bag'
    writer = Writer(bag, version=9, storage_plugin=storage)
    writer.open()
    connection = writer.add_connection('/joint_states', JOINT_STATE, typestore=TYPESTORE)
    for k in range(300):
        writer.write(connection, k * 1_000_000, cdr(k))
    before = snapshot(bag, tmp_path / 'before')
    flush_storage(writer)
    for k in range(300, 350):  # after the last flush: lost in a crash now
        writer.write(connection, k * 1_000_000, cdr(k))
    after = snapshot(bag, tmp_path / 'after')
    writer.close()
    assert reindex.main([str(before)]) == 2  # rosbags holds it all in memory (mcap) or uncommitted
    assert reindex.main([str(after)]) == 0
    assert contents(after) == [('/joint_states', k * 1_000_000, cdr(k)) for k in range(300)]


def test_a_flush_without_sync_writes_the_mcap_chunk_and_leaves_sqlite3_uncommitted(tmp_path):
    """``sync=None``: what SIGKILL needs (the chunk in the file), not what a power loss needs."""
    calls = []
    for storage in (StoragePlugin.MCAP, StoragePlugin.SQLITE3):
        bag = tmp_path / storage.name
        writer = Writer(bag, version=9, storage_plugin=storage)
        writer.open()
        connection = writer.add_connection('/joint_states', JOINT_STATE, typestore=TYPESTORE)
        for k in range(100):
            writer.write(connection, k * 1_000_000, cdr(k))
        flush_storage(writer, None)
        snapshot(bag, tmp_path / f'{storage.name}_unsynced')
        flush_storage(writer, calls.append)
        writer.close()
    assert reindex.main([str(tmp_path / 'MCAP_unsynced')]) == 0
    assert len(contents(tmp_path / 'MCAP_unsynced')) == 100
    assert reindex.main([str(tmp_path / 'SQLITE3_unsynced')]) == 2  # nothing committed yet
    assert len(calls) == 1 and isinstance(calls[0], int)  # mcap's descriptor; sqlite3 commits


def test_syncer_syncs_on_its_thread_and_keeps_the_error():
    """The recorder's fsync thread: a request returns at once; a failure is kept, not raised."""
    syncer = Syncer()
    with tempfile.TemporaryFile() as file:
        file.write(b'x')
        file.flush()
        syncer.request(file.fileno())
        syncer.stop()
    assert syncer.error is None and not syncer._thread.is_alive()
    syncer = Syncer()
    with pytest.raises(OSError):
        os.fstat(9999)  # a descriptor that is not open: fsync fails with EBADF
    syncer.request(9999)
    syncer.stop()
    assert isinstance(syncer.error, OSError)


def write_batches(bag, storage, batches=12, size=40, compression=False):
    """Write a closed bag in batches, flushed after each; return [(file size, messages)]."""
    writer = Writer(bag, version=9, storage_plugin=storage)
    if compression:
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    writer.open()
    connection = writer.add_connection('/joint_states', JOINT_STATE, typestore=TYPESTORE)
    reference = writer.add_connection('/reference', 'std_msgs/msg/Float64', typestore=TYPESTORE)
    float64 = TYPESTORE.types['std_msgs/msg/Float64']
    boundaries = []
    k = 0
    for _batch in range(batches):
        for _ in range(size):
            writer.write(connection, k * 1_000_000, cdr(k))
            if k % 100 == 0:
                writer.write(reference, k * 1_000_000,
                             TYPESTORE.serialize_cdr(float64(data=k * 1e-6),
                                                     'std_msgs/msg/Float64'))
            k += 1
        flush_storage(writer)
        boundaries.append((storage_file(bag).stat().st_size, sum(writer.counts.values())))
    writer.close()
    return boundaries


def cut(source, tmp_path, name, size):
    """Return a bag directory holding the first ``size`` bytes of a storage file, no metadata."""
    bag = tmp_path / name
    bag.mkdir()
    (bag / (name + source.suffix)).write_bytes(source.read_bytes()[:size])
    return bag


@pytest.mark.parametrize('compression', [False, True])
def test_mcap_cut_anywhere_gives_back_every_chunk_before_the_cut(tmp_path, compression):
    whole = tmp_path / 'whole'
    boundaries = write_batches(whole, StoragePlugin.MCAP, compression=compression)
    original = contents(whole)
    source = storage_file(whole)
    size = source.stat().st_size
    from mcap.reader import make_reader  # independent of rosbags and of reindex
    with source.open('rb') as stream:
        indexes = make_reader(stream).get_summary().chunk_indexes
    assert len(indexes) == len(boundaries)  # one chunk per flush
    ends = [(i.chunk_start_offset + i.chunk_length, n) for i, (_, n) in zip(indexes, boundaries)]
    rng = random.Random(9)
    offsets = sorted({end + d for end, _ in ends for d in (-1, 0, 1)}
                     | {rng.randrange(size) for _ in range(15)} | {size - 1, size})
    for i, offset in enumerate(offsets):
        expected = max((n for end, n in ends if end <= offset), default=0)
        bag = cut(source, tmp_path, f'cut{i}', offset)
        code = reindex.main([str(bag)])
        if expected == 0:
            assert code == 2, offset
            continue
        assert code == 0, offset
        assert contents(bag) == original[:expected], offset
        assert (bag / (bag.name + '.mcap.damaged')).read_bytes() == source.read_bytes()[:offset]


def test_mcap_from_another_writer_with_lz4_chunks_and_crcs(tmp_path):
    """The independent mcap writer: schemas and channels outside the chunks, lz4, CRCs."""
    from mcap.writer import CompressionType, Writer as McapWriter
    path = tmp_path / 'other.mcap'
    msgdef, _ = TYPESTORE.generate_msgdef(JOINT_STATE, ros_version=2)
    with path.open('wb') as stream:
        writer = McapWriter(stream, chunk_size=2000, compression=CompressionType.LZ4)
        writer.start('ros2', 'test')
        schema = writer.register_schema(JOINT_STATE, 'ros2msg', msgdef.encode())
        channel = writer.register_channel('/joint_states', 'cdr', schema,
                                          {'offered_qos_profiles': ''})
        for k in range(400):
            writer.add_message(channel, k * 1_000_000, cdr(k), k * 1_000_000)
        writer.finish()
    data = path.read_bytes()
    previous = 0
    for i, offset in enumerate(range(len(data) // 8, len(data) + 1, len(data) // 8)):
        bag = cut(path, tmp_path, f'cut{i}', offset)
        assert reindex.main([str(bag)]) == 0
        got = contents(bag)
        assert got == [('/joint_states', k * 1_000_000, cdr(k)) for k in range(len(got))]
        assert len(got) >= previous
        previous = len(got)
    assert previous == 400
    bag = cut(path, tmp_path, 'flipped', len(data))  # a chunk that fails its CRC is skipped
    raw = bytearray((bag / 'flipped.mcap').read_bytes())
    raw[len(raw) // 3] ^= 0xFF
    (bag / 'flipped.mcap').write_bytes(bytes(raw))
    assert reindex.main([str(bag)]) == 0
    got = contents(bag)
    assert 300 < len(got) < 400
    assert set(got) < {('/joint_states', k * 1_000_000, cdr(k)) for k in range(400)}


def test_sqlite3_cut_anywhere_gives_back_a_prefix(tmp_path):
    whole = tmp_path / 'whole'
    write_batches(whole, StoragePlugin.SQLITE3)
    original = contents(whole)
    source = storage_file(whole)
    size = source.stat().st_size
    rng = random.Random(3)
    previous = 0
    for i, offset in enumerate(sorted({rng.randrange(size) for _ in range(25)} | {size})):
        bag = cut(source, tmp_path, f'cut{i}', offset)
        code = reindex.main([str(bag)])
        assert code in (0, 2), offset
        if code == 0:
            got = contents(bag)
            assert got == original[:len(got)], offset
            assert len(got) >= previous
            previous = len(got)
    assert previous == len(original)


def test_reindex_keeps_topics_types_definitions_qos_and_the_damaged_file(tmp_path, capsys):
    from sma_laguerre_control.nodes.recorder import offered_qos
    whole = tmp_path / 'whole'
    writer = Writer(whole, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    qos = [offered_qos(RELIABLE)]
    connection = writer.add_connection('/joint_states', JOINT_STATE, typestore=TYPESTORE,
                                       offered_qos_profiles=qos)
    for k in range(100):
        writer.write(connection, 5 + k, cdr(k))
    writer.close()
    source = storage_file(whole)
    bag = cut(source, tmp_path, 'bag', source.stat().st_size - 1)  # no footer: all the data
    assert reindex.main([str(bag)]) == 0
    out = capsys.readouterr().out
    assert 'recovered 100 messages on 1 topic into' in out and '/joint_states  100' in out
    assert f'kept the damaged original bag.mcap as {bag / "bag.mcap.damaged"}' in out
    assert contents(bag) == contents(whole)
    with Reader(whole) as a, Reader(bag) as b:
        for x, y in zip(a.connections, b.connections, strict=True):
            assert (x.topic, x.msgtype, x.msgdef, x.digest, x.ext) == \
                (y.topic, y.msgtype, y.msgdef, y.digest, y.ext)
        assert b.message_count == 100
    import yaml
    metadata = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert metadata['version'] == 9 and metadata['relative_file_paths'] == ['bag.mcap']
    assert reindex.main([str(bag)]) == 0  # whole now: nothing to do
    assert 'nothing to do' in capsys.readouterr().out
    assert sorted(p.name for p in bag.iterdir()) == ['bag.mcap', 'bag.mcap.damaged',
                                                     'metadata.yaml']


def test_sqlite3_uncommitted_transaction_is_rolled_back_in_a_copy(tmp_path):
    """A crash in a transaction leaves a hot journal; the original pair is kept untouched."""
    bag = tmp_path / 'bag'
    writer = Writer(bag, version=9, storage_plugin=StoragePlugin.SQLITE3)
    writer.open()
    connection = writer.add_connection('/joint_states', JOINT_STATE, typestore=TYPESTORE)
    for k in range(200):
        writer.write(connection, k, cdr(k))
    flush_storage(writer)
    writer.storage.conn.execute('PRAGMA cache_size = 1')  # spill the next pages to the file
    for k in range(200, 2000):
        writer.write(connection, k, cdr(k))
    crashed = snapshot(bag, tmp_path / 'crashed')
    writer.close()
    journal = crashed / 'crashed.db3-journal'
    assert journal.exists()
    originals = {p.name: p.read_bytes() for p in crashed.iterdir()}
    assert reindex.main([str(crashed)]) == 0
    assert contents(crashed) == [('/joint_states', k, cdr(k)) for k in range(200)]
    assert (crashed / 'crashed.db3.damaged').read_bytes() == originals['crashed.db3']
    assert (crashed / 'crashed.db3.damaged-journal').read_bytes() == \
        originals['crashed.db3-journal']


# Over ROS ------------------------------------------------------------------------------------
def nanoseconds(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


@pytest.mark.ros
def test_progress_carries_the_stamp_of_the_latest_measurement_written(tmp_path):
    domain = 163
    published = [(100 + k, 1000 * k) for k in range(1, 46)]
    with Graph(domain, log_dir=tmp_path / 'logs') as graph, probe(domain) as (node, spin):
        progress = []
        node.create_subscription(Header, '/recorder/progress',
                                 lambda m: progress.append((m.stamp.sec, m.stamp.nanosec)),
                                 RELIABLE)
        publisher = node.create_publisher(JointState, 'joint_states', RELIABLE)
        graph.start('recorder', {'output': str(tmp_path / 'bag'), 'topics': ['joint_states']})
        assert spin(60.0, until=lambda: publisher.get_subscription_count() > 0
                    and node.count_publishers('/recorder/progress') > 0), \
            graph.log_tail('recorder')
        spin(1.0)
        assert progress == []  # nothing written yet: nothing to report
        for sec, nanosec in published:
            message = JointState(name=['wire'], position=[0.0], velocity=[0.0], effort=[0.0])
            message.header.stamp.sec, message.header.stamp.nanosec = sec, nanosec
            publisher.publish(message)
        assert spin(20.0, until=lambda: progress and progress[-1] == published[-1]), progress
        codes = graph.stop()
        assert codes == {'recorder': 0}, graph.failures(codes)
    assert set(progress) <= set(published) and progress == sorted(progress)
    assert analysis.read_bag(tmp_path / 'bag').time.size == len(published)


@pytest.mark.ros
def test_with_sim_time_the_recorder_stamps_each_message_with_the_latest_clock(tmp_path):
    """
    use_sim_time: receipt stamps are the latest /clock, read by the recorder's own raw reader.

    rclpy's TimeSource subscription is gone (one /clock subscriber: the recorder's), the
    node's /diagnostics stamps follow /clock, and a change of use_sim_time is refused.
    """
    domain = 164
    clocks = [5_000_000_000, 5_001_000_000, 7_250_000_000]
    with Graph(domain, log_dir=tmp_path / 'logs') as graph, probe(domain) as (node, spin):
        stamps, progress = [], []
        node.create_subscription(
            DiagnosticArray, '/diagnostics', lambda m: stamps.append(
                m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec), 10)
        node.create_subscription(Header, '/recorder/progress',
                                 lambda m: progress.append(nanoseconds(m.stamp)), RELIABLE)
        clock = node.create_publisher(Clock, '/clock', QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE))
        samples = node.create_publisher(JointState, 'joint_states', RELIABLE)
        graph.start('recorder', {'output': str(tmp_path / 'bag'), 'use_sim_time': True,
                                 'topics': ['joint_states']})
        assert spin(60.0, until=lambda: samples.get_subscription_count() > 0
                    and clock.get_subscription_count() > 0), graph.log_tail('recorder')
        assert node.count_subscribers('/clock') == 1  # the recorder's raw one only
        for k, ns in enumerate(clocks):
            message = Clock()
            message.clock.sec, message.clock.nanosec = divmod(ns, 1_000_000_000)
            clock.publish(message)
            # its /diagnostics are stamped with the clock it has: then it has this one
            assert spin(20.0, until=lambda: stamps and stamps[-1] == ns), (stamps, ns)
            sample = JointState(name=['wire'], position=[0.0], velocity=[0.0], effort=[0.0])
            sample.header.stamp.sec = k + 1
            samples.publish(sample)
            assert spin(20.0, until=lambda: progress and progress[-1] == (k + 1) * 10**9)
        client = node.create_client(SetParameters, '/recorder/set_parameters')
        request = SetParameters.Request(parameters=[Parameter(name='use_sim_time', value=(
            ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=False)))])
        result = call(spin, client, request).results[0]
        assert not result.successful and 'at the start only' in result.reason, result
        codes = graph.stop()
        assert codes == {'recorder': 0}, graph.failures(codes)
    with AnyReader([tmp_path / 'bag']) as reader:
        received = [stamp for _, stamp, _ in reader.messages()]
    assert received == clocks


@pytest.mark.ros
def test_a_recorder_closed_writes_what_reached_it_and_no_callback_took(tmp_path):
    """
    What reached the recorder's middleware is in the bag, though no callback took it (drain).

    The recorder runs in this process and is never spun after it subscribed: a burst of
    commands, acknowledged by its middleware, is in the bag after ``close`` only because
    ``drain`` takes it (the end of a lockstep run, or a recorder behind, leaves such a
    backlog in a recorder that stops).
    """
    import rclpy
    from rclpy.duration import Duration
    from std_msgs.msg import Float64
    from sma_laguerre_control.nodes.recorder import RecorderNode
    burst = HISTORY_DEPTH * 3 // 4
    queue = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=burst,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
    rclpy.init(args=['--ros-args', '-p', f'output:={tmp_path / "bag"}', '-p',
                     'topics:=[voltage_command]'], domain_id=166)
    try:
        sender = rclpy.create_node('sender')
        commands = sender.create_publisher(Float64, 'voltage_command', queue)
        recorder = RecorderNode()
        for _ in range(600):  # discovery, by hand: the recorder is never spun
            recorder._discover()
            if commands.get_subscription_count() > 0:
                break
            time.sleep(0.05)
        assert commands.get_subscription_count() > 0, 'the recorder never subscribed'
        for k in range(burst):
            commands.publish(Float64(data=k * 1e-3))
        assert commands.wait_for_all_acked(Duration(seconds=30.0))  # in its middleware
        recorder.close()
        recorder.destroy_node()
        sender.destroy_node()
    finally:
        rclpy.try_shutdown()
    with AnyReader([tmp_path / 'bag']) as reader:
        values = [reader.deserialize(raw, c.msgtype).data for c, _, raw in reader.messages()]
    assert values == [k * 1e-3 for k in range(burst)]


@pytest.mark.ros
def test_an_optional_topic_that_appears_late_is_still_recorded(tmp_path):
    """After 5 s with only optional topics missing the recorder looks once a second: still."""
    domain = 165
    with Graph(domain, log_dir=tmp_path / 'logs') as graph, probe(domain) as (node, spin):
        counts = []

        def keep(message):
            for status in message.status:
                if status.name == 'recorder':
                    counts.extend(int(kv.value) for kv in status.values
                                  if kv.key == 'messages /self_sensing')
        node.create_subscription(DiagnosticArray, '/diagnostics', keep, 10)
        samples = node.create_publisher(JointState, 'joint_states', RELIABLE)
        for topic in ('reference', 'voltage_command', 'laguerre_weights'):
            node.create_publisher(Header, topic, RELIABLE)  # present: only optional ones miss
        graph.start('recorder', {'output': str(tmp_path / 'bag')})
        assert spin(60.0, until=lambda: samples.get_subscription_count() > 0)
        spin(DISCOVERY_QUIET * 0.1 + 1.0)  # past the quiet period: only optional ones missing
        late = node.create_publisher(JointState, 'self_sensing', RELIABLE)
        assert spin(30.0, until=lambda: late.get_subscription_count() > 0), \
            graph.log_tail('recorder')
        late.publish(JointState(name=['wire'], position=[0.001], effort=[7.0]))
        assert spin(20.0, until=lambda: counts and counts[-1] == 1), counts
        codes = graph.stop()
        assert codes == {'recorder': 0}, graph.failures(codes)


@pytest.mark.ros
@pytest.mark.parametrize('storage, domain', [('mcap', 161), ('sqlite3', 162)])
def test_sigkill_loses_at_most_about_the_last_second(tmp_path, storage, domain):
    """
    The recorder killed mid-run: reindex gives back every sample up to ~1 s before.

    mcap: up to about the last ``CHUNK_PERIOD`` (0.1 s; 0.5 s allowed for the progress
    topic's own 0.1 s timer and a loaded machine); sqlite3: about the last ``FLUSH_PERIOD``.
    """
    bag = tmp_path / 'bag'
    deep = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=HISTORY_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
    with Graph(domain, Graph.config('single_wire'), log_dir=tmp_path / 'logs') as graph, \
            probe(domain) as (node, spin):
        seen, written = [], []
        node.create_subscription(JointState, 'joint_states',
                                 lambda m: seen.append(nanoseconds(m.header.stamp)), deep)
        node.create_subscription(Header, '/recorder/progress',
                                 lambda m: written.append(nanoseconds(m.stamp)), RELIABLE)
        graph.start('recorder', {'output': str(bag), 'storage': storage,
                                 'topics': ['joint_states', '/diagnostics']})
        graph.start('plant', {'time_mode': 'realtime', 'duration': 0.0})
        assert spin(60.0, until=lambda: written), graph.log_tail('recorder')
        spin(4.0)  # a few seconds of recording: several flushes
        codes = graph.stop(['recorder'], sig=signal.SIGKILL)
        assert codes == {'recorder': -signal.SIGKILL}
        last_written = written[-1]  # what the recorder had written by the kill, at least
        codes = graph.stop()
        assert codes['plant'] == 0, graph.failures(codes)
    assert not (bag / 'metadata.yaml').exists()
    with pytest.raises(analysis.BagError, match='reindex'):
        analysis.read_bag(bag)
    assert reindex.main([str(bag)]) == 0
    assert analysis.read_bag(bag).time.size > 1000  # analysable
    recovered = np.array(measurement_stamps(bag))
    print(f'{storage}: recovered {recovered.size} samples, the last '
          f'{(last_written - recovered[-1]) * 1e-9:.3f} s before the last one reported written')
    allowed = 500_000_000 if storage == 'mcap' else 1_500_000_000
    assert recovered[-1] >= last_written - allowed
    assert recovered[-1] - recovered[0] >= 2_000_000_000
    # Every sample the probe got (it cannot take all of 1 kHz) in that span is in the bag.
    between = [s for s in seen if recovered[0] <= s <= recovered[-1]]
    assert len(between) > 100 and set(between) <= set(recovered.tolist())
