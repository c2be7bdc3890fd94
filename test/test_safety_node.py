"""
The plant node's safety layer over DDS: a runaway command trips, ``~/arm``, disarmed at start.

As test_nodes.py: the plant runs as a process (``graph.Graph``), the test talks to it through a
probe node on the same domain, which stands in for a controller that commands 3 V for ever.
The node cannot publish the simulated wire's true temperature (a real wire has none to give),
so the lockstep test replays the same SafetyLayer and SingleWire offline: the plant must apply
exactly the voltages they apply, which keep the true temperature below the limit
(test_safety.py makes that claim for the default limits).
"""

import os
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
from ros_probe import probe
from sensor_msgs.msg import JointState
from sma_laguerre_control.nodes.graph import Graph
from sma_laguerre_control.safety import SafetyLayer, SafetyLimits, ThermalModel
from sma_laguerre_control.scenario.rigs import load_rig
from std_msgs.msg import Float64
from std_srvs.srv import SetBool

pytestmark = [pytest.mark.integration, pytest.mark.ros]
"""Nodes as processes over DDS (not in make check)."""

assert os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'LOCALHOST'  # conftest.py sets it

OK, WARN, ERROR = b'\x00', b'\x01', b'\x02'
DISARMED = 'disarmed: 0 V on every wire (~/arm true arms)'


def offline_runaway(samples, limits):
    """Return (applied voltages, true temperatures): 3 V through a SafetyLayer on rig A."""
    rig_file = load_rig('single_wire')
    rig = rig_file.build()
    layer = SafetyLayer(ThermalModel.of_wire(rig_file.wire), limits, ('wire',),
                        rig_file.ambient.temperature, armed=True)
    currents = [0.0]
    applied, true = [], []
    for _ in range(samples):
        safe = layer.apply((3.0,), 1e-3, None, currents)
        rig.apply(safe, 1e-3)
        currents[0] = rig.current
        applied.append(safe[0])
        true.append(rig.temperature)
    return np.array(applied), np.array(true), layer


def plant_statuses(statuses):
    """Return a subscription callback keeping the plant's DiagnosticStatus messages."""
    def keep(message):
        statuses.extend(s for s in message.status if s.name == 'plant')
    return keep


def values_of(status):
    return {kv.key: kv.value for kv in status.values}


def test_a_runaway_command_trips_and_the_voltage_comes_back_after_cooling(tmp_path):
    """
    Lockstep, 3 V for ever: the plant applies the offline SafetyLayer's voltages to the bit.

    Limit 60 degC, back below 40 degC: cut at the limit, 0 V while it cools, 3 V again. At the
    first cut the probe stops answering until /diagnostics has said ERROR and why
    (lockstep: the plant waits, the trip holds).
    """
    domain = 171
    limits = SafetyLimits(temperature_limit=60.0, temperature_hysteresis=20.0)
    duration = 8.0
    samples = {}
    statuses = []
    state = {'paused': False}
    with Graph(domain, Graph.config('single_wire'), log_dir=tmp_path / 'logs') as graph, \
            probe(domain) as (node, spin):
        command = node.create_publisher(Float64, 'voltage_command', 10)

        def on_sample(message):  # the stand-in controller: 3 V for every sample
            stamp = message.header.stamp
            key = stamp.sec * 1_000_000_000 + stamp.nanosec
            samples[key] = message.effort[0]  # a re-published sample counts once
            if key and message.effort[0] == 0.0 and not state.get('seen'):
                state['seen'] = state['paused'] = True  # the first cut: wait for diagnostics
            if not state['paused']:
                command.publish(Float64(data=3.0))

        node.create_subscription(JointState, 'joint_states', on_sample, 1000)
        node.create_subscription(DiagnosticArray, '/diagnostics', plant_statuses(statuses), 50)
        plant = graph.start('plant', {
            'time_mode': 'lockstep', 'duration': duration, 'wait_for_subscribers': 1,
            'start_delay': 0.5, 'temperature_limit': limits.temperature_limit,
            'temperature_hysteresis': limits.temperature_hysteresis})
        assert spin(120.0, lambda: state['paused']), graph.log_tail('plant')
        assert spin(20.0, lambda: any(s.level == ERROR for s in statuses)), statuses[-1:]
        tripped = next(s for s in statuses if s.level == ERROR)
        state['paused'] = False
        command.publish(Float64(data=3.0))  # answer the sample that waited
        assert spin(240.0, lambda: plant.poll() is not None), graph.log_tail('plant')
        assert plant.returncode == 0, graph.log_tail('plant')
        spin(1.5)  # the last diagnostics
    efforts = np.array([samples[k] for k in sorted(samples)])
    assert efforts.size == int(duration * 1000) + 1  # every sample, in order
    applied, true, layer = offline_runaway(efforts.size - 1, limits)
    np.testing.assert_array_equal(efforts[1:], applied)  # what the plant applied, to the bit
    cut = int(np.argmax(applied == 0.0))
    back = cut + int(np.argmax(applied[cut:] == 3.0))
    assert 0 < cut < back and layer.trips >= 2  # cut, came back, cut again
    print(f'plant over DDS: cut after {cut} ms, 3 V again after {back} ms, {layer.trips} trips '
          f'in {duration:g} s; true peak {true.max():.3f} degC (limit 60)')
    assert true.max() < limits.temperature_limit
    # /diagnostics said why while the trip held, with the estimate and the count
    assert 'safety trip, 0 V: wire: estimated temperature' in tripped.message
    assert 'reaches the limit 60 degC' in tripped.message and 'below 40 degC' in tripped.message
    values = values_of(tripped)
    assert values['armed'] == 'True' and values['safety trips'] == '1'
    assert float(values['estimated temperature degC']) >= 59.0
    assert float(values['temperature degC']) < 60.0  # the simulated wire's own
    assert values['last safety trip'] in tripped.message
    final = values_of(statuses[-1])
    assert int(final['safety trips']) == layer.trips == int(final['over-temperature trips'])
    # every trip logged once, not per sample
    log = graph.log_tail('plant', 10_000)
    assert log.count('safety trip at t = ') == layer.trips, log


def call(node, spin, client, value):
    future = client.call_async(SetBool.Request(data=value))
    assert spin(10.0, future.done)
    return future.result()


def test_arm_service_and_a_plant_started_disarmed(tmp_path):
    """
    armed_at_start false: 0 V whatever is commanded, WARN; ~/arm true arms, false disarms.

    Arming is refused while a trip holds (limit 40 degC here), and accepted once cooled.
    """
    domain = 172
    efforts, statuses = [], []
    with Graph(domain, Graph.config('single_wire'), log_dir=tmp_path / 'logs') as graph, \
            probe(domain) as (node, spin):
        graph.start('plant', {'armed_at_start': False, 'temperature_limit': 40.0,
                              'temperature_hysteresis': 10.0, 'command_timeout': 2.0})
        node.create_subscription(JointState, 'joint_states',
                                 lambda m: efforts.append(m.effort[0]), 1000)
        node.create_subscription(DiagnosticArray, '/diagnostics', plant_statuses(statuses), 50)
        command = node.create_publisher(Float64, 'voltage_command', 10)
        arm = node.create_client(SetBool, '/plant/arm')
        assert arm.wait_for_service(timeout_sec=30.0)

        def drive(seconds, until=None):
            """Command 3 V every 10 ms (a controller gone wrong); stop early at ``until``."""
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                command.publish(Float64(data=3.0))
                spin(0.01)
                if until is not None and until():
                    return True
            return False

        assert spin(30.0, lambda: len(efforts) > 100)
        statuses.clear()
        drive(2.5)
        assert efforts and set(efforts) == {0.0}  # disarmed: 0 V whatever is commanded
        # WARN; on a loaded machine an ERROR for missed periods may come first, and says it too
        assert statuses and all(s.level != OK and s.message.endswith(DISARMED) and
                                values_of(s)['armed'] == 'False' for s in statuses)
        assert any(s.level == WARN for s in statuses) or all(
            'sample periods missed' in s.message for s in statuses), statuses[-1]

        answer = call(node, spin, arm, True)
        assert answer.success and answer.message.startswith('armed'), answer.message
        efforts.clear()
        assert drive(10.0, lambda: 3.0 in efforts and efforts[-1] == 0.0)  # heats, then trips
        answer = call(node, spin, arm, False)
        assert answer.success and answer.message.startswith('disarmed'), answer.message
        answer = call(node, spin, arm, True)  # still hot: the trip holds
        assert not answer.success, answer.message
        assert 'refused while a trip holds' in answer.message and 'still disarmed' in (
            answer.message) and 'estimated temperature' in answer.message
        efforts.clear()
        drive(8.0)  # it cools below 30 degC (4.3 s from 40), but nobody armed it
        assert efforts and set(efforts) == {0.0}

        answer = call(node, spin, arm, True)
        assert answer.success and answer.message.startswith('armed'), answer.message
        efforts.clear()
        assert drive(5.0, lambda: 3.0 in efforts)
        answer = call(node, spin, arm, False)
        assert answer.success and 'disarmed' in answer.message
        spin(0.2)
        efforts.clear()
        drive(1.0)
        assert efforts and set(efforts) == {0.0}
        codes = graph.stop()
        assert codes == dict.fromkeys(codes, 0), graph.failures(codes)
    log = graph.log_tail('plant', 10_000)
    assert 'safety: disarmed (0 V until ~/arm)' in log and '~/arm True: refused' in log, log


def test_the_plant_publishes_the_displacement_sensed_from_the_wire_resistance(tmp_path):
    """
    Lockstep, rig A with ``self_sensing: single_wire``: the estimate follows the measurement.

    The stand-in controller heats the wire at 3 V for 7 s and lets it cool at the 0.3 V
    sense voltage for 5 s (R needs a current); self_sensing carries, per sample and with the
    sample's stamp, the displacement estimated from V / I and that resistance.
    """
    domain = 173
    measured, sensed = {}, {}
    with Graph(domain, Graph.config('single_wire'), log_dir=tmp_path / 'logs') as graph, \
            probe(domain) as (node, spin):
        command = node.create_publisher(Float64, 'voltage_command', 10)

        def key(message):
            return message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec

        def on_sample(message):
            measured[key(message)] = message.position[0]
            command.publish(Float64(data=3.0 if key(message) < 7_000_000_000 else 0.3))

        def on_sensed(message):
            sensed[key(message)] = (message.position[0], message.effort[0])

        node.create_subscription(JointState, 'joint_states', on_sample, 1000)
        node.create_subscription(JointState, 'self_sensing', on_sensed, 1000)
        plant = graph.start('plant', {
            'time_mode': 'lockstep', 'duration': 12.0, 'wait_for_subscribers': 1,
            'start_delay': 0.5, 'self_sensing': 'single_wire'})
        assert spin(240.0, lambda: plant.poll() is not None), graph.log_tail('plant')
        assert plant.returncode == 0, graph.log_tail('plant')
        spin(1.0, lambda: len(sensed) >= len(measured))
    stamps = sorted(measured)
    assert len(stamps) == 12_001 and sorted(sensed) == stamps  # one estimate per sample
    y = np.array([measured[k] for k in stamps])
    d = np.array([sensed[k][0] for k in stamps])
    r = np.array([sensed[k][1] for k in stamps])
    assert np.isnan(d[0]) and np.isnan(r[0])  # at rest, before any current: not measured
    after = np.arange(len(stamps)) >= 200  # the 100 ms moving average has filled
    error = d[after] - y[after]
    rms = float(np.sqrt(np.mean(error ** 2)))
    print(f'self-sensing over DDS: R {np.nanmin(r):.3f} to {np.nanmax(r):.3f} ohm, stroke '
          f'{1e3 * y.max():.3f} mm, estimate - measurement RMS {1e3 * rms:.4f} mm, max '
          f'{1e3 * np.abs(error).max():.4f} mm')
    assert y.max() > 2.5e-3 and y[-1] < y.max() - 1e-3  # it contracted, and extended again
    assert 5.6 < np.nanmin(r) < np.nanmax(r) < 6.7
    assert rms < 0.1e-3


@pytest.mark.parametrize('params, reason', [
    ({'self_sensing': 'single_wire', 'rig': 'antagonistic'}, 'rig A (one wire) only'),
    ({'self_sensing': 'no_such_calibration'}, 'no_such_calibration.yaml'),
    ({'self_sensing': 'single_wire', 'sample_rate': 500.0}, 'calibrated at 0.001 s per sample'),
])
def test_a_self_sensing_calibration_the_plant_cannot_use_is_refused(tmp_path, params, reason):
    with Graph(174, Graph.config('single_wire'), log_dir=tmp_path / 'logs') as graph:
        graph.start('plant', params)
        assert graph.wait('plant', timeout=60.0) == 2
        assert reason in graph.log_tail('plant')
