"""
The nodes over real DDS: separate processes, a domain of their own, localhost discovery.

Each test starts its nodes with ``graph.Graph`` and talks to them from this process through a
probe node on the same domain, as an outside tool (ros2 topic pub, rqt) would.
"""

from contextlib import contextmanager
import json
import os
import signal
import subprocess
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
from sma_laguerre_control import analysis, analyze
from sma_laguerre_control.graph import executable, Graph, isolated_environment
from std_msgs.msg import Float64

assert os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'LOCALHOST'  # conftest.py sets it


@contextmanager
def probe(domain_id):
    """Yield (node, spin) on the domain: a node of this test process, outside the package."""
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = rclpy.create_node('probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)

    def spin(seconds, until=None):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.02)
            if until is not None and until():
                return True
        return False

    try:
        yield node, spin
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)


def diagnostic_statuses(bag, node_name):
    """Return a node's DiagnosticStatus messages recorded in a bag, in order."""
    from rosbags.highlevel import AnyReader
    statuses = []
    with AnyReader([bag]) as reader:
        connections = [c for c in reader.connections if c.topic == '/diagnostics']
        for connection, _, raw in reader.messages(connections=connections):
            statuses += [status for status in reader.deserialize(raw, connection.msgtype).status
                         if status.name.endswith(node_name)]
    return statuses


def diagnostic_values(bag, node_name, key):
    """Return the values of one key in a node's /diagnostics messages recorded in a bag."""
    return [kv.value for status in diagnostic_statuses(bag, node_name)
            for kv in status.values if kv.key == key]


def lockstep_run(graph, names, plant_params, listeners, wall_limit):
    """Start nodes in lockstep, then the plant; wait for the plant to finish its duration."""
    for name, params in names:
        graph.start(name, {'time_mode': 'lockstep', **params})
    graph.start('plant', {'time_mode': 'lockstep', 'wait_for_subscribers': listeners,
                          'start_delay': 0.5, **plant_params})
    assert graph.wait('plant', timeout=wall_limit) == 0
    codes = graph.stop()
    assert all(code == 0 for code in codes.values()), graph.failures(codes)


def test_reference_from_outside_is_tracked_on_rig_a(tmp_path):
    """A reference published by another process is tracked: within 2 % after 30 s (r = 0)."""
    domain = 111
    bag = tmp_path / 'bag'
    with Graph(domain, Graph.config('single_wire'), log_dir=tmp_path / 'logs') as graph, \
            probe(domain) as (node, _spin):
        publisher = node.create_publisher(Float64, 'reference', 10)  # as ros2 topic pub
        graph.start('recorder', {'time_mode': 'lockstep', 'output': str(bag),
                                 'use_sim_time': True})
        for name in ('identifier', 'controller'):
            graph.start(name, {'time_mode': 'lockstep'})
        plant = graph.start('plant', {'time_mode': 'lockstep', 'duration': 30.0,
                                      'wait_for_subscribers': 3, 'start_delay': 1.0})
        deadline = time.monotonic() + 240.0
        while plant.poll() is None and time.monotonic() < deadline:
            publisher.publish(Float64(data=0.002))
            time.sleep(0.1)
        assert plant.poll() == 0
        codes = graph.stop()
        assert all(code == 0 for code in codes.values()), graph.failures(codes)
    signals = analysis.read_bag(bag)
    for topic in ('/reference', '/joint_states', '/voltage_command', '/laguerre_weights',
                  '/diagnostics'):
        assert signals.topics.get(topic, 0) > 0, topic
    assert signals.topics['/joint_states'] == 30_001  # every sample, none lost
    # rig A without a generator: the optional default topics are absent, and that is no warning
    recorder = diagnostic_statuses(bag, 'recorder')
    assert recorder and recorder[-1].level == 0, recorder[-1].message  # OK (an int in rosbags)
    assert np.all((signals.applied >= 0.0) & (signals.applied <= 3.0))
    final = float(np.mean(signals.output[signals.time > 29.0]))
    print(f'rig A over ROS: {final * 1e3:.4f} mm after 30 s for a 2 mm reference')
    assert final == pytest.approx(0.002, rel=0.02)
    # Recorder to analyze, end to end.
    assert analyze.main([str(bag), '--json', str(tmp_path / 'criteria.json'),
                         '--plots', str(tmp_path / 'plots')]) == 0
    criteria = json.loads((tmp_path / 'criteria.json').read_text())
    assert criteria['missing'] == [] and len(criteria['steps']) == 1
    assert criteria['steps'][0]['settled'] and criteria['mean']['MSSE'] < 2.0
    assert (tmp_path / 'plots' / 'identification_error.png').exists()


def test_rig_b_graph_splits_the_command_by_sign_and_tracks_both_ways(tmp_path):
    """Rig B (robust profile, config/): +0.5 mm then -0.5 mm, each reached within 10 s."""
    domain = 112
    bag = tmp_path / 'bag'
    with Graph(domain, Graph.config('antagonistic'), log_dir=tmp_path / 'logs') as graph:
        lockstep_run(graph, [
            ('recorder', {'output': str(bag), 'use_sim_time': True,
                          'topics': ['joint_states', 'voltage_command', 'voltage_left',
                                     'voltage_right', 'reference']}),
            ('identifier', {}), ('controller', {}), ('antagonistic_split', {}),
            ('reference_generator', {'levels': [0.5e-3, -0.5e-3], 'step_duration': 10.0,
                                     'scale': 1.0, 'offset': 0.0}),
        ], {'duration': 20.0}, listeners=4, wall_limit=300.0)
    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as reader:
        series = {}
        for connection, _, raw in reader.messages():
            message = reader.deserialize(raw, connection.msgtype)
            if connection.topic == '/joint_states':
                series.setdefault('y', []).append(message.position[0])
                value = message.effort[0]
            else:
                value = message.data
            series.setdefault(connection.topic, []).append(value)
    command, left, right = (np.array(series[t]) for t in
                            ('/voltage_command', '/voltage_left', '/voltage_right'))
    assert command.size == left.size == right.size == 20_001
    np.testing.assert_array_equal(left, np.where(command < 0.0, -command, 0.0))
    np.testing.assert_array_equal(right, np.where(command > 0.0, command, 0.0))
    assert np.all((command >= -3.0) & (command <= 3.0))
    assert (command < 0.0).any() and (command > 0.0).any()  # both wires were driven
    effort = np.array(series['/joint_states'])
    assert np.all(np.abs(effort) <= 3.0)
    y = np.array(series['y'])
    assert np.mean(y[9000:10000]) == pytest.approx(0.5e-3, rel=0.05)  # the right wire pulled
    assert np.mean(y[19000:20000]) == pytest.approx(-0.5e-3, rel=0.05)  # then the left one


def lockstep_steps(graph, bag):
    """Run the 3 s staircase of the lockstep tests in a graph; return the bag's signals."""
    lockstep_run(graph, [
        ('recorder', {'output': str(bag), 'use_sim_time': True}),
        ('identifier', {}), ('controller', {}),
        ('reference_generator', {'levels': [1e-3, 3e-3, 2e-3], 'step_duration': 1.0}),
    ], {'duration': 3.0}, listeners=4, wall_limit=240.0)
    return analysis.read_bag(bag)


def offline_steps(settings):
    """Return the offline closed loop's run of the same staircase on rig A."""
    from sma_laguerre_control.experiments import make_plant, Spec
    from sma_laguerre_control.loop import ClosedLoop
    reference = np.repeat([1e-3, 3e-3, 2e-3], 1000)
    return ClosedLoop(settings, 1e-3).run(make_plant(Spec('graph', 'graph')), reference)


def test_lockstep_is_repeatable_and_changes_the_reference_on_its_sample(tmp_path):
    """Two lockstep runs of the same steps give the same samples as each other and offline."""
    runs = []
    for run in range(2):
        with Graph(116, Graph.config('single_wire'), log_dir=tmp_path / f'logs{run}') as graph:
            runs.append(lockstep_steps(graph, tmp_path / f'bag{run}'))
    first, second = runs
    assert first.time.size == second.time.size == 3001
    np.testing.assert_array_equal(first.output, second.output)
    np.testing.assert_array_equal(first.applied, second.applied)  # every command the same
    # reference_stamped names its sample: each level starts exactly at its step time
    changes = first.time[1:][np.diff(first.reference) != 0.0]
    np.testing.assert_allclose(changes, [1.0, 2.0], atol=1e-9)
    assert first.reference[0] == 1e-3 and first.reference[-1] == 2e-3
    # the controller waited for each sample's stamped reference instead of timing out
    stale = diagnostic_values(tmp_path / 'bag0', 'controller', 'stale references')
    assert stale and set(stale) == {'0'}
    # and the graph (robust profile, config/) computes what the offline loop computes
    from sma_laguerre_control.loop import LoopSettings
    offline = offline_steps(LoopSettings())
    np.testing.assert_array_equal(first.output[:3000], offline.output)
    np.testing.assert_array_equal(first.applied[1:], offline.command)
    np.testing.assert_array_equal(first.weights[:3000], offline.weights)
    projected = [int(v) for v in diagnostic_values(tmp_path / 'bag0', 'identifier',
                                                   'projections')]
    assert projected and projected[-1] > 0  # the projection worked, and it is reported


def test_the_paper_profile_graph_is_the_offline_paper_loop(tmp_path):
    """config/paper.yaml after the rig's file gives the article's settings, to the bit."""
    from sma_laguerre_control.loop import profile
    files = [Graph.config('single_wire'), Graph.config('paper')]
    with Graph(118, files, log_dir=tmp_path / 'logs') as graph:
        signals = lockstep_steps(graph, tmp_path / 'bag')
    offline = offline_steps(profile('paper'))
    np.testing.assert_array_equal(signals.output[:3000], offline.output)
    np.testing.assert_array_equal(signals.applied[1:], offline.command)
    assert np.unique(np.diff(np.nonzero(np.diff(signals.applied))[0])).min() == 1  # every sample


def test_lockstep_goes_on_when_the_reference_generator_dies(tmp_path):
    """Killing the generator costs one stale reference, not a wait on every sample."""
    domain = 117
    bag = tmp_path / 'bag'
    with Graph(domain, Graph.config('single_wire'), log_dir=tmp_path / 'logs') as graph, \
            probe(domain) as (node, spin):
        graph.start('recorder', {'time_mode': 'lockstep', 'output': str(bag),
                                 'use_sim_time': True})
        for name in ('identifier', 'controller', 'reference_generator'):
            graph.start(name, {'time_mode': 'lockstep'})
        counted = []
        node.create_subscription(JointState, 'joint_states', lambda m: counted.append(1), 10)
        plant = graph.start('plant', {'time_mode': 'lockstep', 'duration': 6.0,
                                      'wait_for_subscribers': 5, 'start_delay': 1.0})
        assert spin(120.0, lambda: len(counted) > 500)
        graph.processes['reference_generator'].kill()
        # at 0.5 s per sample (weights_timeout) the remaining samples would take over an hour
        assert plant.wait(timeout=240.0) == 0
        codes = graph.stop(['recorder', 'identifier', 'controller'])
        assert codes == dict.fromkeys(codes, 0), graph.failures(codes)
    signals = analysis.read_bag(bag)
    assert signals.time.size == 6001
    stale = [int(v) for v in diagnostic_values(bag, 'controller', 'stale references')]
    assert stale and max(stale) == 1


def set_parameters(node, spin, target, values):
    client = node.create_client(SetParameters, f'/{target}/set_parameters')
    assert client.wait_for_service(timeout_sec=10.0)
    request = SetParameters.Request()
    for name, value in values:
        if isinstance(value, int):
            kind = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
        else:
            kind = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
        request.parameters.append(Parameter(name=name, value=kind))
    future = client.call_async(request)
    assert spin(10.0, future.done)
    return future.result().results


def test_bad_parameters_are_refused_with_a_reason(tmp_path):
    domain = 113
    with Graph(domain, Graph.config('single_wire'), log_dir=tmp_path / 'logs') as graph, \
            probe(domain) as (node, spin):
        graph.start('controller')
        cases = [('prediction_horizon', 0, 'prediction_horizon'),
                 ('voltage_min', 5.0, 'limits'),
                 ('control_weight', -1.0, 'control_weight'),
                 ('laguerre_order', 3, 'read-only')]
        for name, value, reason in cases:
            (result,) = set_parameters(node, spin, 'controller', [(name, value)])
            assert not result.successful, name
            assert reason in result.reason, (name, result.reason)
        (result,) = set_parameters(node, spin, 'controller', [('prediction_horizon', 15)])
        assert result.successful
        client = node.create_client(GetParameters, '/controller/get_parameters')
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(GetParameters.Request(names=['prediction_horizon']))
        assert spin(10.0, future.done)
        assert future.result().values[0].integer_value == 15
    for name, arguments, words in (
            ('controller', ['model_input:=power'], ('model_input', 'power')),
            ('identifier', ['model_period:=0.0105'], ('model period', 'whole number')),
            ('controller', ['control_profile:=fast'], ('control_profile', 'fast')),
            ('identifier', ['gain_sign:=0.5'], ('gain_sign', '0.5')),
            ('controller', ['static_gain:=0.0', 'initial_weights:=[0.001,0.0]'],
             ('initial_weights', '5 finite numbers')),
            ('identifier', ['static_gain:=-0.001'], ('projection', 'right side'))):
        options = [part for argument in arguments for part in ('-p', argument)]
        done = subprocess.run([executable(name), '--ros-args', *options],
                              env=isolated_environment(domain), capture_output=True, text=True,
                              timeout=60)
        assert done.returncode == 2, (arguments, done.stderr)
        assert all(word in done.stderr for word in words), done.stderr
        assert 'Traceback' not in done.stderr


def test_watchdog_trips_and_recovers(tmp_path):
    domain = 114
    with Graph(domain, Graph.config('single_wire'), log_dir=tmp_path / 'logs') as graph, \
            probe(domain) as (node, spin):
        graph.start('controller', {'measurement_timeout': 0.3})
        commands, levels = [], []
        node.create_subscription(Float64, 'voltage_command', lambda m: commands.append(m.data),
                                 10)
        node.create_subscription(
            DiagnosticArray, '/diagnostics',
            lambda m: levels.extend(s.level for s in m.status if s.name == 'controller'), 10)
        samples = node.create_publisher(JointState, 'joint_states', 10)
        reference = node.create_publisher(Float64, 'reference', 10)
        assert spin(10.0, lambda: samples.get_subscription_count() > 0)
        message = JointState(name=['wire'], position=[0.0], velocity=[0.0], effort=[0.0])
        clock = node.get_clock()

        def feed(seconds):
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                message.header.stamp = clock.now().to_msg()
                samples.publish(message)
                reference.publish(Float64(data=0.002))
                spin(0.005)

        feed(1.5)
        assert commands and commands[-1] > 0.0  # heating towards 2 mm
        commands.clear()
        levels.clear()
        spin(2.0)  # measurements stop
        assert commands and all(c == 0.0 for c in commands), commands[-5:]
        assert b'\x02' in levels  # ERROR on /diagnostics
        levels.clear()
        feed(2.5)  # they return
        assert commands[-1] > 0.0
        assert levels and levels[-1] == b'\x00'


def test_nodes_exit_cleanly_on_sigint_and_sigterm_and_the_bag_reads_back(tmp_path):
    domain = 115
    bag = tmp_path / 'bag'
    with Graph(domain, Graph.config('antagonistic'), log_dir=tmp_path / 'logs') as graph, \
            probe(domain) as (node, spin):
        graph.start('recorder', {'output': str(bag), 'storage': 'sqlite3'})
        for name in ('identifier', 'controller', 'antagonistic_split', 'reference_generator',
                     'plant'):
            graph.start(name)
        counted = []
        node.create_subscription(JointState, 'joint_states', lambda m: counted.append(1), 10)
        assert spin(30.0, lambda: len(counted) > 500)  # the realtime loop runs
        time.sleep(1.0)
        codes = graph.stop(['recorder', 'controller', 'antagonistic_split'], signal.SIGTERM)
        codes.update(graph.stop(['plant', 'identifier', 'reference_generator'],
                                signal.SIGINT))
    assert codes == dict.fromkeys(codes, 0), graph.failures(codes)
    signals = analysis.read_bag(bag)
    assert signals.topics['/joint_states'] > 500
    assert (bag / 'metadata.yaml').read_text().count('offered_qos_profiles') >= 5
