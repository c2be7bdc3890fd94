"""
The nodes over real DDS: separate processes, a domain of their own, localhost discovery.

Each test starts its nodes with ``graph.Graph`` and talks to them from this process through a
probe node on the same domain, as an outside tool (ros2 topic pub, rqt) would.
"""

import json
import os
import signal
import subprocess
import time

from diagnostic_msgs.msg import DiagnosticArray
from helpers import busy
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically
from ros_probe import call, probe
from sensor_msgs.msg import JointState
from sma_laguerre_control import analysis
from sma_laguerre_control.cli import analyze
from sma_laguerre_control.nodes.graph import executable, Graph, isolated_environment
from std_msgs.msg import Float64

pytestmark = [pytest.mark.integration, pytest.mark.ros]
"""Nodes as processes over DDS: minutes (not in make check)."""

assert os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'LOCALHOST'  # conftest.py sets it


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
    """A reference published by another process is tracked: within 2 % after 15 s (r = 0)."""
    domain = 111
    bag = tmp_path / 'bag'
    with Graph(domain, Graph.config('single_wire'), log_dir=tmp_path / 'logs') as graph, \
            probe(domain) as (node, _spin):
        publisher = node.create_publisher(Float64, 'reference', 10)  # as ros2 topic pub
        graph.start('recorder', {'time_mode': 'lockstep', 'output': str(bag),
                                 'use_sim_time': True})
        for name in ('identifier', 'controller'):
            graph.start(name, {'time_mode': 'lockstep'})
        plant = graph.start('plant', {'time_mode': 'lockstep', 'duration': 15.0,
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
    assert signals.topics['/joint_states'] == 15_001  # every sample, none lost
    # rig A without a generator: the optional default topics are absent, and that is no warning
    recorder = diagnostic_statuses(bag, 'recorder')
    assert recorder and recorder[-1].level == 0, recorder[-1].message  # OK (an int in rosbags)
    assert np.all((signals.applied >= 0.0) & (signals.applied <= 3.0))
    final = float(np.mean(signals.output[signals.time > 14.0]))  # (rig A settles in 4.5 s)
    print(f'rig A over ROS: {final * 1e3:.4f} mm after 15 s for a 2 mm reference')
    assert final == pytest.approx(0.002, rel=0.02)
    # Recorder to analyze, end to end.
    assert analyze.main([str(bag), '--json', str(tmp_path / 'criteria.json'),
                         '--plots', str(tmp_path / 'plots')]) == 0
    criteria = json.loads((tmp_path / 'criteria.json').read_text())
    assert criteria['missing'] == [] and len(criteria['steps']) == 1
    assert criteria['steps'][0]['settled'] and criteria['mean']['MSSE'] < 2.0
    assert (tmp_path / 'plots' / 'identification_error.png').exists()


def test_rig_b_graph_splits_the_command_by_sign_and_tracks_both_ways(tmp_path):
    """
    Rig B (robust profile, config/): +0.5 mm then -0.5 mm, each reached within 10 s.

    The six nodes in one process (``composed``: the same samples as separate processes, which
    the lockstep tests of rig A and of the hand check), so that 20 s of rig B take a third of
    the time.
    """
    domain = 112
    bag = tmp_path / 'bag'
    with Graph(domain, Graph.config('antagonistic'), log_dir=tmp_path / 'logs') as graph:
        process = graph.start_composed({
            'recorder': {'time_mode': 'lockstep', 'output': str(bag), 'use_sim_time': True,
                         'topics': ['joint_states', 'voltage_command', 'voltage_left',
                                    'voltage_right', 'reference']},
            'identifier': {'time_mode': 'lockstep'}, 'controller': {'time_mode': 'lockstep'},
            'antagonistic_split': {'time_mode': 'lockstep'},
            'reference_generator': {'time_mode': 'lockstep', 'levels': [0.5e-3, -0.5e-3],
                                    'step_duration': 10.0, 'scale': 1.0, 'offset': 0.0},
            'plant': {'time_mode': 'lockstep', 'duration': 20.0, 'wait_for_subscribers': 4,
                      'start_delay': 0.5}}, label='plant')
        assert process.wait(timeout=300.0) == 0, graph.log_tail('plant')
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


def lockstep_steps(graph, bag, controller=None, plant=None):
    """Run the 3 s staircase of the lockstep tests in a graph; return the bag's signals."""
    lockstep_run(graph, [
        ('recorder', {'output': str(bag), 'use_sim_time': True}),
        ('identifier', {}), ('controller', controller or {}),
        ('reference_generator', {'levels': [1e-3, 3e-3, 2e-3], 'step_duration': 1.0}),
    ], {'duration': 3.0, **(plant or {})}, listeners=4, wall_limit=240.0)
    return analysis.read_bag(bag)


def offline_steps(settings):
    """Return the offline closed loop's run of the same staircase on rig A."""
    from sma_laguerre_control.experiments.runs import make_plant, Spec
    from sma_laguerre_control.core.loop import ClosedLoop
    reference = np.repeat([1e-3, 3e-3, 2e-3], 1000)
    return ClosedLoop(settings, 1e-3).run(make_plant(Spec('graph', 'graph')), reference)


def test_a_lockstep_plant_starts_only_once_its_command_topic_has_a_publisher(tmp_path):
    """
    wait_for_subscribers: joint_states has its subscriber, but no one publishes commands yet.

    The plant says in /diagnostics what it waits for and publishes no sample; once the
    command publisher appears, it runs, and each sample is published once (none waited for the
    lockstep timeout, and none was published again).
    """
    domain = 126
    samples, statuses = [], []
    with Graph(domain, Graph.config('single_wire'), log_dir=tmp_path / 'logs') as graph, \
            probe(domain) as (node, spin):
        node.create_subscription(JointState, 'joint_states', samples.append, 1000)

        def keep(message):
            statuses.extend(s for s in message.status if s.name == 'plant')
        node.create_subscription(DiagnosticArray, '/diagnostics', keep, 50)
        plant = graph.start('plant', {'time_mode': 'lockstep', 'duration': 0.2,
                                      'wait_for_subscribers': 1, 'lockstep_timeout': 60.0})

        def waiting():
            return sum('no publisher on voltage_command' in s.message for s in statuses) >= 3
        assert spin(60.0, waiting), (statuses[-1:], graph.log_tail('plant'))
        assert samples == []  # three reports (a second apart) and not one sample
        command = node.create_publisher(Float64, 'voltage_command', 1000)
        answered = set()

        def answer():
            for message in samples[len(answered):]:
                answered.add((message.header.stamp.sec, message.header.stamp.nanosec))
                command.publish(Float64(data=1.0))
            return plant.poll() is not None
        assert spin(120.0, answer), graph.log_tail('plant')
        assert plant.returncode == 0, graph.log_tail('plant')
    assert len(samples) == len(answered) == 201  # each of the 0.2 s once, none again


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
    from sma_laguerre_control.core.loop import LoopSettings
    offline = offline_steps(LoopSettings())
    np.testing.assert_array_equal(first.output[:3000], offline.output)
    np.testing.assert_array_equal(first.applied[1:], offline.command)
    np.testing.assert_array_equal(first.weights[:3000], offline.weights)
    projected = [int(v) for v in diagnostic_values(tmp_path / 'bag0', 'identifier',
                                                   'projections')]
    assert projected and projected[-1] > 0  # the projection worked, and it is reported


def test_the_composed_graph_is_the_offline_loop_bit_for_bit(tmp_path):
    """The five nodes in one process (``composed``, one executor) compute the same samples."""
    from sma_laguerre_control.core.loop import LoopSettings
    bag = tmp_path / 'bag'
    with Graph(124, Graph.config('single_wire'), log_dir=tmp_path / 'logs') as graph:
        process = graph.start_composed({
            'recorder': {'time_mode': 'lockstep', 'output': str(bag), 'use_sim_time': True},
            'identifier': {'time_mode': 'lockstep'}, 'controller': {'time_mode': 'lockstep'},
            'reference_generator': {'time_mode': 'lockstep', 'levels': [1e-3, 3e-3, 2e-3],
                                    'step_duration': 1.0},
            'plant': {'time_mode': 'lockstep', 'duration': 3.0, 'wait_for_subscribers': 4}})
        assert process.wait(timeout=240.0) == 0, graph.log_tail('composed')
    signals = analysis.read_bag(bag)
    assert signals.time.size == 3001 and not signals.duplicates
    offline = offline_steps(LoopSettings())
    np.testing.assert_array_equal(signals.output[:3000], offline.output)
    np.testing.assert_array_equal(signals.applied[1:], offline.command)
    np.testing.assert_array_equal(signals.weights[:3000], offline.weights)


def test_composed_refuses_a_node_it_does_not_know():
    env = isolated_environment(125)
    result = subprocess.run([executable('composed'), 'plant', 'planner', '--ros-args'],
                            env=env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert result.stderr.strip() == ('composed: unknown node(s) planner; the nodes are plant, '
                                     'identifier, controller, antagonistic_split, '
                                     'reference_generator, recorder')


def test_lockstep_under_load_is_the_offline_loop_bit_for_bit(tmp_path):
    """
    Six CPU-bound processes beside the graph change nothing: every sample is the offline one.

    Wall-clock timeouts that let samples go on with other weights or references, or a
    recorder's keep-last history that drops messages, would show here as samples that differ.
    """
    from sma_laguerre_control.core.loop import LoopSettings
    with busy(6), Graph(121, Graph.config('single_wire'), log_dir=tmp_path / 'logs') as graph:
        # timeouts far shorter than a loaded machine's delays: they may only say so
        signals = lockstep_steps(graph, tmp_path / 'bag', {'weights_timeout': 0.002},
                                 {'lockstep_timeout': 0.01})
    assert signals.time.size == 3001  # every sample in the bag (re-publications counted once)
    assert signals.weights.shape[0] >= 3001 and signals.topics['/voltage_command'] >= 3001
    offline = offline_steps(LoopSettings())
    np.testing.assert_array_equal(signals.output[:3000], offline.output)
    np.testing.assert_array_equal(signals.applied[1:], offline.command)
    np.testing.assert_array_equal(signals.weights[:3000], offline.weights)


def test_realtime_physics_follows_the_wall_clock_under_load(tmp_path):
    """
    A realtime wire does not slow down when the computer does; without commands it cools.

    Six CPU-bound processes beside the plant: it misses timer ticks, and integrates over them.
    Each sample (stamp, y, effort) must be what the rig gives after the wall time its stamp
    says, driven by the efforts received; 3 V for 4 s, then the "controller" stops: 0 V after
    ``command_timeout``. A wire that advanced one period per tick would fall behind the clock.
    """
    from sma_laguerre_control.plant import SingleWire
    from sma_laguerre_control.scenario.rigs import load_rig
    domain = 122
    samples, statuses = [], []

    def on_sample(message):
        stamp = message.header.stamp
        samples.append((stamp.sec * 1_000_000_000 + stamp.nanosec, message.position[0],
                        message.effort[0]))

    with busy(6), Graph(domain, Graph.config('single_wire'), log_dir=tmp_path / 'logs') as graph, \
            probe(domain) as (node, spin):
        graph.start('plant', {'command_timeout': 0.1})
        node.create_subscription(JointState, 'joint_states', on_sample, 1000)
        node.create_subscription(
            DiagnosticArray, '/diagnostics',
            lambda m: statuses.extend(s for s in m.status if s.name == 'plant'), 10)
        command = node.create_publisher(Float64, 'voltage_command', 10)
        assert spin(60.0, lambda: len(samples) > 100)
        end = time.monotonic() + 4.0
        while time.monotonic() < end:
            last_command = node.get_clock().now().nanoseconds  # just before it is sent
            command.publish(Float64(data=3.0))
            spin(0.01)
        spin(6.0)
        # the plant says why (its 1 Hz status; the wait only detects a plant that is gone)
        assert spin(30.0, lambda: any(s.message == 'no command: applying 0 V' for s in statuses))
        codes = graph.stop()
        assert codes == dict.fromkeys(codes, 0), graph.failures(codes)
    stamps, measured, effort = (np.array(column) for column in zip(*samples))
    periods = np.diff(stamps) / 1e6
    assert np.all(periods == np.round(periods)) and periods.min() >= 1  # whole periods
    heated = np.nonzero(effort == 3.0)[0]
    assert heated.size > 100 and heated[-1] + 1 < effort.size, 'the plant never cut the wire'
    assert np.all(effort[heated[-1] + 1:] == 0.0)  # cut, for good
    # Not before command_timeout: the last command reached the plant after the probe sent it
    # (on the stamps' wall clock, a sample stamped to within half a period of its tick). How
    # soon after it is the plant's own clock (test_plant_commands.py), not the load's.
    cut = stamps[heated[-1] + 1] - last_command
    assert cut >= 0.1e9 - 0.5e6, cut
    rig = SingleWire(load_rig('single_wire'))
    truth = [rig.displacement]
    for n, u in zip(periods.astype(int), effort[1:]):
        for _ in range(n):
            x = rig.step(u, 1e-3)
        truth.append(x)
    error = np.abs(np.array(truth) - measured)
    print(f'{stamps.size} samples received in {(stamps[-1] - stamps[0]) * 1e-9:.2f} s of '
          f'stamps; peak {measured.max() * 1e3:.3f} mm, end {measured[-1] * 1e3:.3f} mm; '
          f'largest error {error.max() * 1e6:.1f} um')
    assert error.max() < 2e-5, error.max()  # the sensor's noise, not time lost
    assert measured.max() > 1e-3 and measured[-1] < measured.max() - 0.5e-3  # heated, cooled


def test_one_glitched_measurement_from_another_publisher_changes_nothing(tmp_path):
    """
    A second publisher on joint_states sends position = 10 m once (a glitch, a bad cable).

    Fed to the identifier, it would leave the loop at 3 V for good, the wire at its full
    stroke for a 2 mm reference; the guard holds the command for that sample instead.
    """
    domain = 123
    positions, commands, statuses = [], [], []
    with Graph(domain, Graph.config('single_wire'), log_dir=tmp_path / 'logs') as graph, \
            probe(domain) as (node, spin):
        for name in ('identifier', 'controller', 'plant'):
            graph.start(name)
        node.create_subscription(
            JointState, 'joint_states',
            lambda m: positions.append(m.position[0]) if m.name == ['wire'] else None, 1000)
        node.create_subscription(Float64, 'voltage_command', lambda m: commands.append(m.data),
                                 1000)
        node.create_subscription(
            DiagnosticArray, '/diagnostics',
            lambda m: statuses.extend(s for s in m.status if s.name == 'controller'), 10)
        reference = node.create_publisher(Float64, 'reference', 10)
        glitch = node.create_publisher(JointState, 'joint_states', 10)
        end = time.monotonic() + 12.0
        while time.monotonic() < end:
            reference.publish(Float64(data=0.002))
            spin(0.1)
        message = JointState(name=['glitch'], position=[10.0], velocity=[0.0], effort=[0.0])
        message.header.stamp = node.get_clock().now().to_msg()
        glitch.publish(message)
        before = len(positions)
        end = time.monotonic() + 10.0
        while time.monotonic() < end:
            reference.publish(Float64(data=0.002))
            spin(0.1)
        codes = graph.stop()
        assert codes == dict.fromkeys(codes, 0), graph.failures(codes)
    after = np.array(positions[before:])
    assert after.size > 1000
    print(f'after the glitch: {np.mean(after[-1000:]) * 1e3:.4f} mm for a 2 mm reference')
    assert np.mean(after[-1000:]) == pytest.approx(0.002, rel=0.03)
    assert np.all(np.array(commands) <= 3.0) and not np.all(np.array(commands[-1000:]) == 3.0)
    bad = [int(kv.value) for s in statuses for kv in s.values if kv.key == 'bad samples']
    assert bad and bad[-1] >= 1


def test_the_paper_profile_graph_is_the_offline_paper_loop(tmp_path):
    """config/paper.yaml after the rig's file gives the article's settings, to the bit."""
    from sma_laguerre_control.core.loop import profile
    files = [Graph.config('single_wire'), Graph.config('paper')]
    with Graph(118, files, log_dir=tmp_path / 'logs') as graph:
        signals = lockstep_steps(graph, tmp_path / 'bag')
    offline = offline_steps(profile('paper'))
    np.testing.assert_array_equal(signals.output[:3000], offline.output)
    np.testing.assert_array_equal(signals.applied[1:], offline.command)
    assert np.unique(np.diff(np.nonzero(np.diff(signals.applied))[0])).min() == 1  # every sample


def test_lockstep_pauses_loudly_when_the_reference_generator_dies(tmp_path):
    """
    Without its stamped references a lockstep sample waits: it never goes on with other data.

    (A timeout that let the run go on with the last reference would make the result depend on
    the machine's load.) The controller says why on its log and on /diagnostics.
    """
    domain = 117
    with Graph(domain, Graph.config('single_wire'), log_dir=tmp_path / 'logs') as graph, \
            probe(domain) as (node, spin):
        for name in ('identifier', 'controller', 'reference_generator'):
            graph.start(name, {'time_mode': 'lockstep', 'weights_timeout': 0.2})
        stamps, statuses = [], []
        node.create_subscription(
            JointState, 'joint_states',
            lambda m: stamps.append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec), 1000)
        node.create_subscription(
            DiagnosticArray, '/diagnostics',
            lambda m: statuses.extend(s for s in m.status if s.name == 'controller'), 10)
        plant = graph.start('plant', {'time_mode': 'lockstep', 'duration': 60.0,
                                      'wait_for_subscribers': 4, 'start_delay': 1.0})
        assert spin(120.0, lambda: len(stamps) > 500)
        graph.processes['reference_generator'].kill()
        # the waits only detect a node that is gone: the run is judged by its stamps
        assert spin(60.0, lambda: any('paused' in s.message for s in statuses))
        spin(2.0)  # what was on its way has come
        stalled = max(stamps)
        spin(2.0)
        assert plant.poll() is None and max(stamps) == stalled  # re-publications only
        assert stalled < 60 * 10**9  # far from the end of the run
        codes = graph.stop(['plant', 'identifier', 'controller'])
        assert codes == dict.fromkeys(codes, 0), graph.failures(codes)
    log = graph.log_tail('controller', 200)
    assert 'lockstep paused' in log and 'reference_generator' in log, log


def set_parameters(node, spin, target, values):
    client = node.create_client(SetParameters, f'/{target}/set_parameters')
    request = SetParameters.Request()
    for name, value in values:
        if isinstance(value, int):
            kind = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
        else:
            kind = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
        request.parameters.append(Parameter(name=name, value=kind))
    return call(spin, client, request).results


def test_bad_parameters_are_refused_with_a_reason(tmp_path):
    domain = 113
    with Graph(domain, Graph.config('single_wire'), log_dir=tmp_path / 'logs') as graph, \
            probe(domain) as (node, spin):
        graph.start('controller')
        cases = [('prediction_horizon', 0, 'prediction_horizon'),
                 ('voltage_min', 5.0, 'below voltage_max'),
                 ('control_weight', -1.0, 'control_weight'),
                 ('laguerre_order', 3, 'read-only')]
        for name, value, reason in cases:
            (result,) = set_parameters(node, spin, 'controller', [(name, value)])
            assert not result.successful, name
            assert reason in result.reason, (name, result.reason)
        (result,) = set_parameters(node, spin, 'controller', [('prediction_horizon', 15)])
        assert result.successful
        client = node.create_client(GetParameters, '/controller/get_parameters')
        response = call(spin, client, GetParameters.Request(names=['prediction_horizon']))
        assert response.values[0].integer_value == 15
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


def get_parameters(node, spin, target, names):
    client = node.create_client(GetParameters, f'/{target}/get_parameters')
    response = call(spin, client, GetParameters.Request(names=list(names)))
    return [v.double_value if v.type == ParameterType.PARAMETER_DOUBLE else v.string_value
            for v in response.values]


def test_a_parameter_batch_is_checked_whole_and_applied_only_when_accepted(tmp_path):
    """
    set_parameters_atomically: validated on the merged values; a refused batch changes nothing.

    [voltage_min 1.0, voltage_max 0.5] is refused and leaves the law as it was; the pair
    [4.0, 5.0], valid only together, is accepted.
    """
    domain = 119
    with Graph(domain, Graph.config('single_wire'), log_dir=tmp_path / 'logs') as graph, \
            probe(domain) as (node, spin):
        graph.start('controller')
        limits = {}

        def on_diagnostics(message):
            for status in message.status:
                if status.name == 'controller':
                    values = {kv.key: kv.value for kv in status.values}
                    limits['law'] = (float(values['voltage min V']),
                                     float(values['voltage max V']))

        node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 10)
        client = node.create_client(SetParametersAtomically,
                                    '/controller/set_parameters_atomically')
        assert client.wait_for_service(timeout_sec=10.0)

        def atomically(low, high):
            request = SetParametersAtomically.Request(parameters=[
                Parameter(name=name, value=ParameterValue(
                    type=ParameterType.PARAMETER_DOUBLE, double_value=value))
                for name, value in (('voltage_min', low), ('voltage_max', high))])
            return call(spin, client, request).result

        def law_limits(expected):
            limits.clear()
            assert spin(10.0, lambda: limits.get('law') == expected), limits
            return True

        refused = atomically(1.0, 0.5)
        assert not refused.successful and 'nothing changed' in refused.reason
        assert get_parameters(node, spin, 'controller', ['voltage_min', 'voltage_max']) == [
            0.0, 3.0]
        assert law_limits((0.0, 3.0))  # the law runs with what the parameters say
        accepted = atomically(4.0, 5.0)  # valid together, not one at a time over [0, 3]
        assert accepted.successful, accepted.reason
        assert get_parameters(node, spin, 'controller', ['voltage_min', 'voltage_max']) == [
            4.0, 5.0]
        assert law_limits((4.0, 5.0))
        (one,) = set_parameters(node, spin, 'controller', [('voltage_max', 3.5)])
        assert not one.successful and 'voltage_max (3.5 V)' in one.reason  # 4.0 stays
        assert law_limits((4.0, 5.0))


def test_per_node_overrides_win_over_the_config_file(tmp_path):
    """config/single_wire.yaml says recorder: storage: mcap; Graph.start(..., sqlite3) wins."""
    domain = 120
    bag = tmp_path / 'bag'
    with Graph(domain, Graph.config('single_wire'), log_dir=tmp_path / 'logs') as graph, \
            probe(domain) as (node, spin):
        graph.start('recorder', {'output': str(bag), 'storage': 'sqlite3'})
        graph.start('controller', {'measurement_timeout': 0.25})  # the file says 0.5
        assert spin(20.0, lambda: node.count_publishers('/diagnostics') >= 2)
        assert get_parameters(node, spin, 'controller', ['measurement_timeout']) == [0.25]
        spin(1.0)
        codes = graph.stop()
        assert codes == dict.fromkeys(codes, 0), graph.failures(codes)
    assert list(bag.glob('*.db3')) and not list(bag.glob('*.mcap'))
    assert 'sqlite3' in (bag / 'metadata.yaml').read_text()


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
        recorded = [0]

        def on_diagnostics(message):
            for status in message.status:
                if status.name == 'recorder':
                    values = {kv.key: kv.value for kv in status.values}
                    recorded[0] = int(values.get('messages /joint_states', 0))
        node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 10)
        # The realtime loop runs and the recorder has written 500 samples (it subscribes once
        # it sees the topic, a discovery round after the others: on a loaded machine that
        # took more than a second, so a fixed sleep was not enough).
        assert spin(60.0, lambda: recorded[0] > 500), graph.log_tail('recorder')
        codes = graph.stop(['recorder', 'controller', 'antagonistic_split'], signal.SIGTERM)
        codes.update(graph.stop(['plant', 'identifier', 'reference_generator'],
                                signal.SIGINT))
    assert codes == dict.fromkeys(codes, 0), graph.failures(codes)
    signals = analysis.read_bag(bag)
    assert signals.topics['/joint_states'] > 500
    assert (bag / 'metadata.yaml').read_text().count('offered_qos_profiles') >= 5
