"""
A hand over DDS: five antagonistic fingers (ten wires) in one graph, as config/hand.yaml runs it.

In lockstep the graph computes what the offline hand loop computes (``experiments.hands``), to
the bit, idle or beside six CPU-bound processes; each joint is then what its actuator alone
gives (a ``ClosedLoop`` of that finger). A fault on one wire or one sensor (an over-
temperature trip, a glitch, a stuck sensor, NaN) leaves the other joints as they were, to the
bit.
"""

import math
import os

from helpers import busy
import numpy as np
import pytest
from ros_probe import probe
from sensor_msgs.msg import JointState
from sma_laguerre_control import analysis
from sma_laguerre_control.core.joints import JointsLoop
from sma_laguerre_control.core.loop import ClosedLoop
from sma_laguerre_control.experiments.hands import hand_settings, joint_references, run_hand
from sma_laguerre_control.nodes.graph import Graph, RIG_NODES
from sma_laguerre_control.nodes.qos import SAMPLE_QOS
from sma_laguerre_control.plant import joint_seeds, MeasuredHand, MeasuredPlant
from sma_laguerre_control.scenario import load_hand
from sma_laguerre_control.scenario.references import load_joints_reference
from std_msgs.msg import Float64MultiArray
import yaml

pytestmark = [pytest.mark.integration, pytest.mark.ros]
"""Nodes as processes over DDS: minutes (not in make check)."""

assert os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'LOCALHOST'  # conftest.py sets it

DT = 1e-3
FINGERS = ('thumb', 'index', 'middle', 'ring', 'little')
LEVELS = [0.3e-3, 0.8e-3, -0.4e-3, 0.5e-3]
"""A short staircase within every finger's reach, m (rig B's protocol takes 240 s)."""


def references(tmp_path, step=1.5, delay=0.3, thumb=None):
    """Write a joints reference: LEVELS, each finger ``delay`` s after the one before it."""
    (tmp_path / 'steps.yaml').write_text(yaml.safe_dump({
        'kind': 'reference', 'source': 'test', 'profile': 'steps', 'step_duration': step,
        'levels': LEVELS}))
    joints = {name: {'profile': 'steps.yaml', 'delay': delay * k}
              for k, name in enumerate(FINGERS)}
    if thumb is not None:  # the thumb held at one reference: scale 0, offset the reference
        joints['thumb'] = {'profile': 'steps.yaml', 'scale': 0.0, 'offset': thumb}
    path = tmp_path / 'joints.yaml'
    path.write_text(yaml.safe_dump({'kind': 'joints_reference', 'source': 'test',
                                    'joints': joints}, sort_keys=False))
    return path


def hand_graph(tmp_path, domain, reference, duration, composed=True, **overrides):
    """Run the hand's graph in lockstep on a joints reference; return its bag's HandSignals."""
    bag = tmp_path / 'bag'
    nodes = {}
    for name in RIG_NODES['hand']:
        params = {'time_mode': 'lockstep', **overrides.get(name, {})}
        if name == 'recorder':
            params.update(output=str(bag), use_sim_time=True)
        elif name == 'reference_generator':
            params.update(profile=str(reference))
        elif name == 'plant':
            params.update(duration=duration, wait_for_subscribers=4, start_delay=0.5)
        nodes[name] = params
    with Graph(domain, Graph.config('hand'), log_dir=tmp_path / 'logs') as graph:
        if composed:
            process = graph.start_composed(nodes, label='plant')
            assert process.wait(timeout=300.0) == 0, graph.log_tail('plant')
        else:
            for name, params in nodes.items():
                graph.start(name, params)
            assert graph.wait('plant', timeout=300.0) == 0, graph.log_tail('plant')
            codes = graph.stop()
            assert all(code == 0 for code in codes.values()), graph.failures(codes)
    return bag, analysis.read_joints(bag)


def assert_joint_is_offline(signals, offline, k):
    """Joint k of the bag is joint k of the offline hand loop, sample for sample, to the bit."""
    n = offline.output.shape[0]
    assert signals.time.size == n + 1  # and the last sample, whose command ends the run
    np.testing.assert_array_equal(signals.output[:n], offline.output[:, k])
    np.testing.assert_array_equal(signals.applied[1:], offline.command[:, k])
    np.testing.assert_array_equal(signals.weights[:n], offline.weights[:, k])
    np.testing.assert_array_equal(signals.reference[:n], offline.reference[:, k])


def test_the_hand_graph_under_load_is_the_offline_hand_loop(tmp_path):
    """Separate processes beside six CPU-bound ones: the same samples as offline."""
    reference = references(tmp_path)
    duration = 1.0
    with busy(6):
        _bag, hand = hand_graph(tmp_path, 202, reference, duration, composed=False,
                                controller={'weights_timeout': 0.002},
                                plant={'lockstep_timeout': 0.01})
    offline = run_hand(reference=reference, duration=duration)
    for k, name in enumerate(FINGERS):
        assert_joint_is_offline(hand.joints[name], offline, k)


def plant_statuses(bag, name):
    """Return the plant's DiagnosticStatus messages (of one joint) recorded in a bag, in order."""
    from rosbags.highlevel import AnyReader
    statuses = []
    with AnyReader([bag]) as reader:
        connections = [c for c in reader.connections if c.topic == '/diagnostics']
        for connection, _, raw in reader.messages(connections=connections):
            statuses += [s for s in reader.deserialize(raw, connection.msgtype).status
                         if s.name == (f'plant: {name}' if name else 'plant')]
    return statuses


def test_an_over_temperature_trip_on_one_wire_leaves_the_other_joints_as_they_were(tmp_path):
    """
    The thumb held beyond its reach: 3 V on its right wire until the plant's safety cuts it.

    Lockstep, one process. The plant's safety layer judges each wire apart: the thumb's right
    wire trips (0 V applied while 3 V is commanded; the plant's /diagnostics name the wire),
    and every other joint is, sample for sample, what the offline hand loop gives (where no
    wire is ever cut), and what its finger alone gives: a ``ClosedLoop`` of its rig, its
    sensor's seed and its settings.
    """
    reference = references(tmp_path, thumb=2e-3)
    duration = 14.0
    bag, hand = hand_graph(tmp_path, 203, reference, duration)
    assert hand.names == FINGERS and not hand.missing and not hand.duplicates
    assert hand.wire_voltages.shape[1] == 10
    offline = run_hand(reference=reference, duration=duration)
    thumb = hand.joints['thumb']
    cut = (thumb.applied == 0.0) & (np.interp(thumb.time, thumb.command_time,
                                              thumb.command) >= 2.999)
    assert np.count_nonzero(cut) > 100, 'the thumb was never cut'
    assert not np.array_equal(thumb.output[:-1], offline.output[:, 0])  # it was cut
    # /diagnostics (1 Hz of wall time) says the trips of the plant, and of which wire
    plant = plant_statuses(bag, '')
    values = {kv.key: kv.value for kv in plant[-1].values}
    assert int(values['over-temperature trips']) >= 1, values
    assert 'thumb_right' in values['last safety trip'], values
    settings, guards = hand_settings()
    rig = load_hand('hand')
    seeds = joint_seeds(0, len(FINGERS))
    for k, name in enumerate(FINGERS[1:], start=1):
        signals = hand.joints[name]
        assert_joint_is_offline(signals, offline, k)
        statuses = plant_statuses(bag, name)
        assert statuses and all(s.level == 0 for s in statuses), statuses[-1:]
        joint = rig.joints[k].rig
        alone = ClosedLoop(settings[k], DT, guards[k]).run(
            MeasuredPlant(joint.build(), joint.make_sensor(seeds[k])), offline.reference[:, k])
        np.testing.assert_array_equal(alone.output, signals.output[:-1])
        np.testing.assert_array_equal(alone.command, signals.applied[1:])
        rows = analysis.steps(signals.time[:-1], signals.reference[:-1], signals.output[:-1])
        assert len(rows) == 4  # each finger's four levels, at its own times
        assert rows == analysis.steps(signals.time[:-1], alone.reference, alone.output)
        assert np.all(np.abs(signals.applied) <= 3.0)


class FaultySensors:
    """
    The measured hand with a fault on some joints' readings (the physics stays true).

    index: one glitch of 20 mm at 1.0 s; middle: stuck from 1.0 s on; ring: NaN for 30
    samples from 1.2 s (a sensor fault, then its recovery). thumb and little: clean.
    """

    def __init__(self, hand):
        self.plant = hand
        self.k = 0
        self.stuck = math.nan

    def step(self, commands, dt):
        y = np.array(self.plant.step(commands, dt), dtype=float)
        k = self.k
        self.k += 1
        if k == 1000:
            y[1] = 0.02
        if k == 1000:
            self.stuck = y[2]
        if k >= 1000:
            y[2] = self.stuck
        if 1200 <= k < 1230:
            y[3] = math.nan
        return y


def test_a_sensor_fault_on_one_joint_leaves_the_other_joints_controlled(tmp_path):
    """
    The identifier and the controller of the hand in lockstep, this test as the plant.

    Each sample goes out on joint_states and the test waits for its joint_commands, so the
    graph is run sample by sample as the offline loop is. The commands are the offline
    loop's on the same faulty readings, to the bit; those of the clean joints are those of a
    run without any fault; the stuck joint gets the safe command (0 V) once its guard has
    seen it; the NaN joint gets it during the fault and is controlled again after it.
    """
    duration = 3.0
    reference = load_joints_reference(references(tmp_path, step=1.0, delay=0.1))
    samples = int(round(duration / DT))
    refs = joint_references(reference, samples)
    domain = 204
    rig = load_hand('hand')
    sensors = FaultySensors(MeasuredHand(rig.build(), rig.make_sensor(0)))
    commands = []
    with Graph(domain, Graph.config('hand'), log_dir=tmp_path / 'logs') as graph, \
            probe(domain) as (node, spin):
        node.create_subscription(Float64MultiArray, 'joint_commands',
                                 lambda m: commands.append(list(m.data)), 1000)
        samples_out = node.create_publisher(JointState, 'joint_states', SAMPLE_QOS)
        stamped = node.create_publisher(JointState, 'reference_stamped', SAMPLE_QOS)
        for name in ('identifier', 'controller'):
            graph.start(name, {'time_mode': 'lockstep'})
        assert spin(60.0, lambda: samples_out.get_subscription_count() >= 2
                    and stamped.get_subscription_count() >= 1
                    and node.count_publishers('joint_commands') >= 1), graph.log_tail(
                        'controller')
        spin(0.5)
        command = np.zeros(len(FINGERS))
        for k in range(samples):
            y = sensors.step(command, DT)
            sec, nanosec = divmod(k * 1_000_000, 1_000_000_000)
            reference_message = JointState(name=list(FINGERS), position=refs[k].tolist())
            reference_message.header.stamp.sec, reference_message.header.stamp.nanosec = (
                sec, nanosec)
            stamped.publish(reference_message)
            sample = JointState(name=list(FINGERS), position=y.tolist(),
                                effort=command.tolist())
            sample.header.stamp.sec, sample.header.stamp.nanosec = sec, nanosec
            samples_out.publish(sample)
            assert spin(30.0, lambda: len(commands) > k), (k, graph.log_tail('controller'))
            command = np.array(commands[k])
        codes = graph.stop()
        assert all(code == 0 for code in codes.values()), graph.failures(codes)
    got = np.array(commands[:samples])
    settings, guards = hand_settings()
    faulty = FaultySensors(MeasuredHand(rig.build(), rig.make_sensor(0)))
    offline = JointsLoop(settings, DT, guards).run(faulty, refs)
    np.testing.assert_array_equal(got, offline.command)
    clean = JointsLoop(settings, DT, guards).run(
        MeasuredHand(rig.build(), rig.make_sensor(0)), refs)
    for k in (0, 4):  # thumb and little: as if nothing had happened
        np.testing.assert_array_equal(got[:, k], clean.command[:, k])
    assert not np.array_equal(got[:, 2], clean.command[:, 2])
    stuck = got[:, 2]
    # the stuck middle finger: 0 V from when its guard saw the input move 0.5 V (its step
    # down at 2.2 s) with a frozen reading, to the end
    safe_from = int(np.flatnonzero(stuck != 0.0)[-1]) + 1
    print(f'the stuck sensor seen at {safe_from * DT:.3f} s')
    assert 2200 < safe_from < 2800
    ring = got[:, 3]
    assert np.all(ring[1220:1230] == 0.0)  # the NaN ring finger: safe during the fault
    assert np.count_nonzero(ring[1400:] != 0.0) > 100  # controlled again after it
    assert np.count_nonzero(got[1000:, 1] != 0.0) > 100  # the glitched index goes on
