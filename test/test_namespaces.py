"""
One graph per actuator, side by side in namespaces, with the shipped config files unchanged.

config/ gives each node's own values under ``/**/<node>``: rcl's parameter files match it with
a node of that name in any namespace (rclpy turns ``/*`` into one ``/name`` and ``/**`` into
any number of them, and matches the node's fully qualified name), so that a plant started
with ``-r __ns:=/w1`` gets what the root's plant gets. A bare ``plant`` would reach only the
root's plant: a namespaced plant would start disarmed, with its defaults.
"""

from pathlib import Path
import re
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from ros_probe import probe
from sensor_msgs.msg import JointState
from sma_laguerre_control import analysis
from sma_laguerre_control.nodes.composed import NODES
from sma_laguerre_control.nodes.graph import Graph
from std_msgs.msg import Float64
import yaml

FILE_SETS = [('single_wire',), ('single_wire', 'paper'), ('single_wire', 'serial'),
             ('antagonistic',), ('antagonistic', 'paper')]
"""The shipped files as they are given: a rig's, then an overlay."""


RCLPY_OWN = ('use_sim_time', 'start_type_description_service')
"""The parameters rclpy declares for every node (no shipped file sets them)."""


def resolved(arguments, name, domain):
    """
    Return (fully qualified name, {parameter: value}) of a node of this process.

    The node is named ``name`` and started with ``--ros-args`` and ``arguments``, as a node
    process is; its parameters are what rclpy takes from the arguments (every override
    declared), without those rclpy declares for every node (``RCLPY_OWN``).
    """
    context = Context()
    rclpy.init(args=['--ros-args', *arguments], context=context, domain_id=domain)
    try:
        node = rclpy.create_node(name, context=context,
                                 automatically_declare_parameters_from_overrides=True)
        try:
            values = {key: p.value for key, p in node.get_parameters_by_prefix('').items()
                      if key not in RCLPY_OWN}
            return node.get_fully_qualified_name(), values
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def file_arguments(paths, namespace=''):
    """Return the arguments of a node started in a namespace with these parameter files."""
    arguments = ['-r', f'__ns:={namespace}'] if namespace else []
    for path in paths:
        arguments += ['--params-file', str(path)]
    return arguments


def expected(paths, node):
    """Return what the files give a node: their /** values, then their /**/<node> ones."""
    shared, own = {}, {}
    for path in paths:
        sections = yaml.safe_load(Path(path).read_text())
        shared.update(sections.get('/**', {}).get('ros__parameters', {}))
        own.update(sections.get(f'/**/{node}', {}).get('ros__parameters', {}))
    return {**shared, **own}


@pytest.mark.parametrize('names', FILE_SETS, ids=['+'.join(names) for names in FILE_SETS])
@pytest.mark.integration
@pytest.mark.ros
def test_the_shipped_files_give_a_node_in_any_namespace_what_they_give_it_in_the_root(names):
    domain = 131
    paths = [Graph.config(name) for name in names]
    for node in NODES:
        want = expected(paths, node)
        for namespace in ('', '/w1', '/lab/w2'):
            fqn, values = resolved(file_arguments(paths, namespace), node, domain)
            assert fqn == f'{namespace}/{node}'
            assert values == want, (fqn, set(values) ^ set(want))
    plant = resolved(file_arguments(paths, '/w1'), 'plant', domain)[1]
    assert plant['armed_at_start'] is ('serial' not in names)  # a real wire: armed by hand


@pytest.mark.integration
@pytest.mark.ros
def test_a_bare_node_name_reaches_only_the_root(tmp_path):
    """The check above can fail: the same file with bare node names, as it was written before."""
    domain = 131
    text = Graph.config('single_wire').read_text()
    bare = tmp_path / 'bare.yaml'
    bare.write_text(re.sub(r'^/\*\*/(\w+):$', r'\1:', text, flags=re.MULTILINE))
    assert bare.read_text() != text and not re.search(r'^/\*\*/', bare.read_text(), re.M)
    root = resolved(file_arguments([bare]), 'plant', domain)[1]
    namespaced = resolved(file_arguments([bare], '/w1'), 'plant', domain)[1]
    assert root['armed_at_start'] is True
    assert 'armed_at_start' not in namespaced and 'rig' not in namespaced  # its defaults
    assert namespaced['sample_rate'] == 1000.0  # /** reaches it


@pytest.mark.integration
@pytest.mark.ros
def test_graph_overrides_win_over_the_file_in_a_namespace_as_in_the_root(tmp_path):
    """
    Graph's per-node overrides (a file for the node's fully qualified name) win everywhere.

    rclpy applies the sections that match a node in the order they first appear in the files,
    not the most specific last: the override's section, which no shipped file has, comes
    last. A ``-p`` value is a ``/**`` one, and the file's ``/**/plant`` wins over it; a node
    renamed with ``__node:=`` gets the ``/**`` values and its overrides, not the sections of
    the name it had.
    """
    domain = 131
    with pytest.raises(ValueError, match='absolute'):
        Graph(domain, namespace='w1')
    for namespace in ('', '/w1'):
        graph = Graph(domain, Graph.config('single_wire'), namespace=namespace,
                      log_dir=tmp_path / (namespace.strip('/') or 'root'))
        command = graph.command('plant', {'armed_at_start': False, 'seed': 3})
        arguments = command[command.index('--ros-args') + 1:]
        assert ('-r' in arguments) == bool(namespace)
        fqn, values = resolved(arguments, 'plant', domain)
        assert fqn == f'{namespace}/plant'
        assert values['armed_at_start'] is False and values['seed'] == 3  # over /**/plant
        assert values['rig'] == 'single_wire' and values['sample_rate'] == 1000.0  # the file's
        override = yaml.safe_load((graph.log_dir / 'plant.params.yaml').read_text())
        assert list(override) == [f'{namespace}/plant']
        file_only = file_arguments([Graph.config('single_wire')], namespace)
        cli = resolved([*file_only, '-p', 'armed_at_start:=false', '-p', 'seed:=3'], 'plant',
                       domain)[1]
        assert cli['armed_at_start'] is True and cli['seed'] == 0  # the file's /**/plant wins
        command = graph.command('controller', {'measurement_timeout': 0.25},
                                node_name='controller_b')
        fqn, values = resolved(command[command.index('--ros-args') + 1:], 'controller', domain)
        assert fqn == f'{namespace}/controller_b'
        assert values['measurement_timeout'] == 0.25 and values['laguerre_order'] == 5
        assert 'voltage_max' not in values  # /**/controller is for a node named controller
        graph.close()


def stamp_ns(message):
    """Return a message's header stamp in integer nanoseconds."""
    return message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec


SET_POINTS = {'/w1': 1.5e-3, '/w2': 2.5e-3}
"""The two actuators' references, m."""
RUN = 15.0
"""Seconds of samples (on their stamps) each actuator runs."""
SETTLED = 3.0
"""The last seconds of the run, over which each output is averaged."""


@pytest.mark.integration
@pytest.mark.ros
def test_two_actuators_side_by_side_each_track_their_own_reference(tmp_path):
    """
    /w1 and /w2 each run plant, identifier and controller from config/single_wire.yaml alone.

    Realtime, as ``ros2 run ... --ros-args -r __ns:=/w1 --params-file single_wire.yaml``:
    each plant is armed by the file (its /diagnostics say so; nothing calls ~/arm), each
    output settles on its own reference (1.5 and 2.5 mm) within 3 %, judged on the samples'
    stamps, and each joint_states carries one plant's samples alone (one grid of sample
    periods, one publisher: the plant of its namespace).
    """
    domain = 132
    config = Graph.config('single_wire')
    samples = {ns: [] for ns in SET_POINTS}
    plants = {f'{ns}/plant': [] for ns in SET_POINTS}

    def keep(message):
        for status in message.status:
            if status.hardware_id in plants:
                plants[status.hardware_id].append(
                    (status.level, status.message, {kv.key: kv.value for kv in status.values}))

    def run_long_enough():
        return all(len(s) > 1 and s[-1][0] - s[0][0] >= RUN * 1e9 for s in samples.values())

    with Graph(domain, config, log_dir=tmp_path / 'w1', namespace='/w1') as w1, \
            Graph(domain, config, log_dir=tmp_path / 'w2', namespace='/w2') as w2, \
            probe(domain, events=True) as (node, spin):
        graphs = {'/w1': w1, '/w2': w2}
        references = {}
        for ns in SET_POINTS:
            node.create_subscription(
                JointState, f'{ns}/joint_states',
                lambda m, s=samples[ns]: s.append((stamp_ns(m), m.position[0], m.effort[0],
                                                   tuple(m.name))), 1000)
            references[ns] = node.create_publisher(Float64, f'{ns}/reference', 10)
        node.create_subscription(DiagnosticArray, '/diagnostics', keep, 50)
        for graph in graphs.values():
            for name in ('identifier', 'controller', 'plant'):
                graph.start(name)  # no overrides: the file alone
        deadline = time.monotonic() + 240.0  # only a guard against a graph that never runs
        endpoints = None
        while not (run_long_enough() and all(plants.values()) and endpoints is not None):
            assert time.monotonic() < deadline, ({ns: len(s) for ns, s in samples.items()},
                                                 w1.log_tail('plant'), w2.log_tail('plant'))
            for ns, publisher in references.items():
                publisher.publish(Float64(data=SET_POINTS[ns]))
            spin(0.1)
            if endpoints is None and all(len(s) > 1000 for s in samples.values()):
                endpoints = graph_endpoints(node)  # the graph, while both run
        for graph in graphs.values():
            codes = graph.stop()
            assert codes == dict.fromkeys(codes, 0), graph.failures(codes)
    for ns in SET_POINTS:
        for topic, (publishers, subscribers) in endpoints[ns].items():
            assert publishers == GRAPH_ENDPOINTS[topic][0], (ns, topic, publishers)
            assert subscribers == GRAPH_ENDPOINTS[topic][1], (ns, topic, subscribers)
    assert endpoints['root'] == {'/joint_states': 0, '/voltage_command': 0,
                                 '/laguerre_weights': 0}  # no node left in the root
    for ns, set_point in SET_POINTS.items():
        stamps, y, effort, names = zip(*samples[ns])
        stamps, y, effort = np.array(stamps), np.array(y), np.array(effort)
        periods = np.diff(stamps) / 1e6  # ms
        # one plant's samples: a single grid of 1 ms periods, in order, none twice
        assert set(names) == {('wire',)}
        assert periods.min() >= 1 and np.all(periods == np.round(periods)), ns
        settled = stamps >= stamps[0] + (RUN - SETTLED) * 1e9
        final = float(np.mean(y[settled]))
        missed = int(round(periods.sum())) + 1 - stamps.size
        print(f'{ns}: {stamps.size} samples over {(stamps[-1] - stamps[0]) * 1e-9:.2f} s of '
              f'stamps ({missed} periods without a sample received); mean of the last '
              f'{SETTLED:.0f} s {final * 1e3:.4f} mm for {set_point * 1e3:.1f} mm '
              f'({(final / set_point - 1) * 100:+.2f} %); effort max {effort.max():.3f} V; '
              f'{len(plants[f"{ns}/plant"])} plant statuses')
        assert final == pytest.approx(set_point, rel=0.03), ns
        assert effort.max() > 0.0 and effort.max() <= 3.0  # armed: the wire was heated
        statuses = plants[f'{ns}/plant']
        assert statuses and all(values['armed'] == 'True' for _, _, values in statuses), (
            statuses[:1])
        assert not any('disarmed' in message for _, message, _ in statuses)


GRAPH_ENDPOINTS = {
    'joint_states': ({'plant'}, {'identifier', 'controller', '/probe'}),
    'voltage_command': ({'controller'}, {'plant'}),
    'laguerre_weights': ({'identifier'}, {'controller'}),
    'reference': ({'/probe'}, {'controller'}),
}
"""Each topic of a namespace: (its publishers, its subscribers); the nodes of the namespace by
name, the probe (root namespace) as /probe."""


def graph_endpoints(node):
    """
    Return the endpoints of each namespace's topics, as the probe sees them in the graph.

    {namespace: {topic: (publisher nodes, subscriber nodes)}}: the nodes of the namespace by
    name, any other by its fully qualified name; and under 'root', the publisher counts of
    the root's topics.
    """
    def names(infos, ns):
        return {info.node_name if info.node_namespace == ns else
                f'{info.node_namespace.rstrip("/")}/{info.node_name}' for info in infos}

    found = {ns: {topic: (names(node.get_publishers_info_by_topic(f'{ns}/{topic}'), ns),
                          names(node.get_subscriptions_info_by_topic(f'{ns}/{topic}'), ns))
                  for topic in GRAPH_ENDPOINTS} for ns in SET_POINTS}
    found['root'] = {topic: node.count_publishers(topic)
                     for topic in ('/joint_states', '/voltage_command', '/laguerre_weights')}
    return found


@pytest.mark.integration
@pytest.mark.ros
def test_the_recorder_and_the_reference_generator_take_their_topics_in_the_namespace(tmp_path):
    """
    A lockstep graph in /w2 (composed): the bag holds /w2's topics, and the loop is the root's.

    The reference_generator publishes /w2/reference and /w2/reference_stamped, the recorder
    records the relative topics in /w2 (and /diagnostics, absolute), and the plant waits for
    its progress on /w2/recorder/progress: every sample is in the bag, the same as the
    offline loop's.
    """
    from rosbags.highlevel import AnyReader
    from sma_laguerre_control.core.loop import ClosedLoop, LoopSettings
    from sma_laguerre_control.experiments.runs import make_plant, Spec
    bag = tmp_path / 'bag'
    with Graph(133, Graph.config('single_wire'), log_dir=tmp_path / 'logs',
               namespace='/w2') as graph:
        process = graph.start_composed({
            'recorder': {'time_mode': 'lockstep', 'output': str(bag), 'use_sim_time': True},
            'identifier': {'time_mode': 'lockstep'}, 'controller': {'time_mode': 'lockstep'},
            'reference_generator': {'time_mode': 'lockstep', 'levels': [1e-3, 3e-3, 2e-3],
                                    'step_duration': 1.0},
            'plant': {'time_mode': 'lockstep', 'duration': 3.0, 'wait_for_subscribers': 4}})
        assert process.wait(timeout=240.0) == 0, graph.log_tail('composed')
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        hardware = set()
        for connection, _, raw in reader.messages(
                connections=[c for c in reader.connections if c.topic == '/diagnostics']):
            message = reader.deserialize(raw, connection.msgtype)
            hardware.update(status.hardware_id for status in message.status)
    assert set(counts) == {'/w2/reference', '/w2/reference_stamped', '/w2/joint_states',
                           '/w2/voltage_command', '/w2/laguerre_weights', '/diagnostics'}
    assert all(counts.values())
    # each node reports once a second of wall time: a short run's bag holds some of them
    assert hardware and hardware <= {f'/w2/{name}' for name in (
        'recorder', 'identifier', 'controller', 'reference_generator', 'plant')}
    signals = analysis.read_bag(bag, namespace='w2')
    assert signals.time.size == 3001 and not signals.duplicates and signals.missing == []
    reference = np.repeat([1e-3, 3e-3, 2e-3], 1000)
    plant = make_plant(Spec('graph', 'graph'))
    offline = ClosedLoop(LoopSettings(), 1e-3).run(plant, reference)
    np.testing.assert_array_equal(signals.output[:3000], offline.output)
    np.testing.assert_array_equal(signals.applied[1:], offline.command)
    np.testing.assert_array_equal(signals.weights[:3000], offline.weights)
