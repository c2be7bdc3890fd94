"""
The serial backend's host side without ROS (hardware/driver.py): time, what was applied, faults.

``SerialPlant`` is fed made-up samples (a stand-in link holds the IDENTIFY and calibration),
so that each rule is checked on its own; the last tests run it against the emulator on a pty
through ``LinkReader``, as the plant node does.
"""

import math
import threading

import pytest
from sma_laguerre_control.hardware.driver import (
    check_device, LinkReader, pwm_volts, SerialPlant)
from sma_laguerre_control.hardware.emulator import DeviceConfig, Emulator
from sma_laguerre_control.hardware.link import Calibration, DeviceLink, LinkError, Reading
from sma_laguerre_control.hardware.protocol import Sample, Status
from sma_laguerre_control.safety import SafetyLayer, SafetyLimits, ThermalModel
from sma_laguerre_control.scenario.rigs import load_rig

CAL = Calibration(m_per_count=1e-5, offset_m=-1e-3, volts_per_count=5.0 / 1023,
                  amps_per_count=1.0 / 1023, supply_voltage=4.0)


class StandInLink:
    """What SerialPlant reads of a link, and the commands it sends."""

    def __init__(self):
        self.identify = DeviceConfig().identify()
        self.calibration = CAL
        self.sent = []
        self.is_open = True

    def command_volts(self, sequence, volts):
        self.sent.append((sequence, [CAL.duty(v) for v in volts]))
        return True


def layer(armed=True):
    rig = load_rig('single_wire')
    return SafetyLayer(ThermalModel.of_wire(rig.wire), SafetyLimits(), ('wire',),
                       rig.ambient.temperature, armed=armed)


def reading(k, duty=0, status=Status(0), position=200, reset=False, stamp_ns=None):
    """Return a Reading of link count k (sequence k mod 2^16), 0.3 A at the duty's voltage."""
    sample = Sample(k & 0xFFFF, status, position, (duty,), (100,), (300,))
    return Reading(sample, k, stamp_ns if stamp_ns is not None else 5_000_000 + k * 1_000_000,
                   CAL.position(position), (duty / 65535,), (CAL.voltage(100),),
                   (CAL.current(300),), reset)


def plant(lockstep=True, armed=True):
    link = StandInLink()
    return SerialPlant(link, layer(armed), 1e-3, lockstep), link


def test_pwm_volts_is_the_duty_at_the_timers_resolution():
    assert pwm_volts(0, 8, 4.0) == 0.0
    assert pwm_volts(65535, 8, 4.0) == 4.0
    assert pwm_volts(49152, 8, 4.0) == pytest.approx(191 / 255 * 4.0)  # 75 %: 3.0 V, 8 bits
    assert pwm_volts(49152, 16, 4.0) == pytest.approx(49152 / 65535 * 4.0)


def test_lockstep_stamps_count_samples_and_keep_gaps_and_go_on_across_a_reset():
    device, _ = plant()
    stamps = []
    for k in (7, 8, 10):  # the first sample is sample 0; one lost sample leaves a gap
        device.take(reading(k))
        stamps.append(device.stamp_ns)
    device.take(reading(0, reset=True))  # the device restarted: the count goes on
    stamps.append(device.stamp_ns)
    device.take(reading(1))
    stamps.append(device.stamp_ns)
    assert stamps == [0, 1_000_000, 3_000_000, 4_000_000, 5_000_000]
    device.take(reading(1))  # a duplicate is not taken twice
    assert device.samples == 5 and device.k == 5


def test_realtime_stamps_are_the_links():
    device, _ = plant(lockstep=False)
    device.take(reading(3, stamp_ns=123_456_789))
    assert device.stamp_ns == 123_456_789


def test_effort_is_the_devices_duty_and_the_estimate_takes_the_measured_power():
    device, _ = plant()
    device.take(reading(0, duty=49152))
    assert device.applied == [pytest.approx(191 / 255 * 4.0)]
    assert device.voltage == [pytest.approx(CAL.voltage(100))]  # measured: to the estimate
    assert device.current == [pytest.approx(CAL.current(300))]
    assert device.safety.power[0] == pytest.approx(
        device.safety.model.power(CAL.voltage(100), CAL.current(300)))


def test_answers_go_through_the_safety_layer():
    device, link = plant(armed=False)
    device.take(reading(0))
    assert device.answer([2.0])
    assert link.sent[-1] == (0, [0])  # disarmed: 0 V
    device.safety.arm()
    device.answer([2.0])
    device.answer([9.0])  # above voltage_limit (3 V)
    assert link.sent[-2:] == [(0, [CAL.duty(2.0)]), (0, [CAL.duty(3.0)])]
    device.answer([math.nan])
    assert link.sent[-1] == (0, [0])


def test_an_out_of_range_sensor_cuts_the_wires_until_it_is_back_for_20_samples():
    device, link = plant()
    device.take(reading(0))
    device.answer([2.0])
    assert link.sent[-1][1] == [CAL.duty(2.0)] and not device.fault
    device.take(reading(1, status=Status.SENSOR_RANGE, position=0))
    assert math.isnan(device.position) and device.sensor_fault
    assert 'position sensor out of range' in device.fault
    device.answer([2.0])
    assert link.sent[-1] == (1, [0])  # from the first sample out of range
    error, text = device.events.popleft()
    assert error and 'SENSOR_RANGE' in text
    for k in range(2, 21):  # 19 in range: still cut
        device.take(reading(k))
        device.answer([2.0])
        assert link.sent[-1] == (k, [0])
    device.take(reading(21))  # the 20th
    device.answer([2.0])
    assert not device.fault and link.sent[-1] == (21, [CAL.duty(2.0)])
    assert device.position == pytest.approx(CAL.position(200))
    assert device.sensor_faults == 1 and device.sensor_range_samples == 1


def test_a_line_that_loses_samples_cuts_the_wires_until_it_recovers():
    device, link = plant()
    k = 0
    for _ in range(100):  # a clean block
        device.take(reading(k))
        k += 1
    assert not device.line_fault
    while k < 200:  # a block where every other sample is lost: 50 %
        device.take(reading(k))
        k += 2
    device.take(reading(k))
    assert device.line_fault and 'the line lost' in device.fault
    device.answer([2.0])
    assert link.sent[-1][1] == [0]
    stop = k + 200
    while k < stop:  # clean again: a block below 10 % ends it
        k += 1
        device.take(reading(k))
    assert not device.line_fault and device.line_faults == 1
    device.answer([2.0])
    assert link.sent[-1][1] == [CAL.duty(2.0)]


def test_the_device_flags_are_counted():
    device, _ = plant()
    device.take(reading(0, status=Status.TIMEOUT | Status.HELD))
    device.take(reading(1, status=Status.OVER_CURRENT))
    assert device.flag_counts[Status.TIMEOUT] == 1 and device.flag_counts[Status.HELD] == 1
    assert device.recent(Status.OVER_CURRENT, 1000) and device.recent(Status.TIMEOUT, 1000)
    assert not device.recent(Status.TIMEOUT, 1)


def test_check_device_refuses_a_device_the_rig_cannot_use():
    identify = DeviceConfig(channels=1, sample_rate_hz=500).identify()
    with pytest.raises(LinkError, match='samples at 500 Hz; sample_rate is 1000 Hz'):
        check_device(identify, 1, 1000.0)
    with pytest.raises(LinkError, match='drives 1 wire'):
        check_device(identify, 2, 500.0)
    check_device(identify, 1, 500.0)


def run_reader(emulator, answer, until, lockstep=True):
    """Drive SerialPlant through LinkReader as the node does; return (plant, reader, events)."""
    link = DeviceLink(emulator.calibration, lockstep=lockstep)
    check_device(link.open(emulator.path), 1, 1000)
    device = SerialPlant(link, layer(), 1e-3, lockstep)
    wake = threading.Event()
    reader = LinkReader(link, 1, 1000, wake.set, reconnect_interval=0.05)
    events = []
    reader.start()
    try:
        for _ in range(200_000):
            if until(device, reader):
                break
            wake.wait(0.05)
            wake.clear()
            while reader.events:
                events.append(reader.events.popleft())
            if reader.readings:
                while reader.readings:
                    device.take(reader.readings.popleft())
                device.answer([answer(device)], reader.lock)
    finally:
        reader.stop()
    return device, reader, events


def test_against_the_emulator_the_applied_voltage_is_the_wires():
    with Emulator('single_wire', 'lockstep') as emulator:
        device, _, events = run_reader(emulator, lambda d: 2.0, lambda d, r: d.k >= 500)
        wire = emulator.rig.wire
        assert device.k == 500 and device.stamp_ns == 500_000_000 and not events
        assert device.applied == [pytest.approx(pwm_volts(CAL.duty(2.0), 8, 4.0))]
        assert device.position == pytest.approx(emulator.rig.displacement, abs=2e-5)
        assert device.current[0] == pytest.approx(wire.current, abs=2e-3)


def test_against_the_emulator_a_reset_is_taken_and_the_count_goes_on():
    with Emulator('single_wire', 'lockstep') as emulator:
        emulator.at(300, emulator.reset)
        device, reader, events = run_reader(emulator, lambda d: 1.0, lambda d, r: d.k >= 600)
        assert device.k == 600 and reader.link.stats.resets == 1
        assert device.stamp_ns == 600_000_000  # no sample twice, none back in time
        assert any('device reset detected' in text for _, text in events)


def test_a_pulled_cable_is_lost_and_a_new_device_on_the_link_is_taken(tmp_path):
    path = tmp_path / 'tty'
    first = Emulator('single_wire', 'lockstep', link=path).start()
    first.at(200, first.pull_cable)
    state = {}

    def until(device, reader):
        if not reader.connected and 'second' not in state:
            state['lost'] = reader.lost_reason
            state['second'] = Emulator('single_wire', 'lockstep', link=path).start()
        return device.k >= 400

    link = DeviceLink(first.calibration, lockstep=True)
    link.open(str(path))
    device = SerialPlant(link, layer(), 1e-3, True)
    wake = threading.Event()
    reader = LinkReader(link, 1, 1000, wake.set, reconnect_interval=0.05)
    events = []
    reader.start()
    try:
        while not until(device, reader):
            wake.wait(0.05)
            wake.clear()
            while reader.events:
                events.append(reader.events.popleft())
            while reader.readings:
                device.take(reader.readings.popleft())
                device.answer([1.0], reader.lock)
    finally:
        reader.stop()
        first.stop()
        state['second'].stop()
    assert 'device lost' in state['lost']
    assert any('device back on' in text for _, text in events)
    assert device.k == 400 and link.stats.losses == 1 and link.stats.reconnects == 1
