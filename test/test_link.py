"""The host link (hardware.link) and the device emulator (hardware.emulator), over real ptys."""

import os
import signal
import subprocess
import sys
import threading
import time

import pytest
from sma_laguerre_control.cli import emulator as emulator_cli
from sma_laguerre_control.hardware.emulator import Device, DeviceConfig, Emulator, pwm_fraction
from sma_laguerre_control.hardware.link import Calibration, DeviceLink, LinkError, LinkLost
from sma_laguerre_control.hardware.protocol import (
    Command, Hello, NOT_MEASURED, PROTOCOL_VERSION, Status)
from sma_laguerre_control.scenario import load_rig

DEATH = 20.0
"""Seconds after which a test takes the other side as dead (never a timing assertion)."""


def answer(link, count, duty, stop=None):
    """Poll and answer every sample with ``duty`` until ``count`` readings; return them."""
    readings = []
    deadline = time.monotonic() + DEATH
    while len(readings) < count:
        assert time.monotonic() < deadline, f'only {len(readings)} samples of {count} came'
        for reading in link.poll(0.5):
            readings.append(reading)
            if stop is not None and stop(reading):
                return readings
            link.command(reading.sequence, [duty] * link.identify.channels)
    return readings


def lockstep(**config):
    """Return a lockstep emulator of rig A at 100 Hz (started by ``with``)."""
    settings = {'sample_rate_hz': 100, 'high_power_periods': 1000, **config}
    return Emulator('single_wire', 'lockstep', seed=7, config=DeviceConfig(**settings))


def test_handshake():
    with lockstep() as emulator, DeviceLink(emulator.calibration, silence_timeout=DEATH) as link:
        identify = link.open(emulator.path)
        assert identify == emulator.config.identify()
        assert identify.version == PROTOCOL_VERSION and identify.channels == 1
        first = answer(link, 3, 0)
    # SAMPLE 0 was sent before the HELLO was taken (RESET): dropped, not answered.
    assert link.stats.before_greeting <= 1  # unless the port's flush took it
    assert not any(Status.RESET in r.status for r in first)
    assert [r.k for r in first] == [1, 2, 3]
    assert isinstance(emulator.received[0], Hello)


def test_closed_loop_matches_the_offline_rig_bit_for_bit():
    duty = 60000  # above max_duty: the device clamps it (DUTY_LIMITED)
    with lockstep() as emulator, DeviceLink(emulator.calibration, silence_timeout=DEATH) as link:
        link.open(emulator.path)
        errors = link.stats.frame_errors  # the tail of a frame cut by the port's flush
        readings = answer(link, 400, duty)
        config, cal = emulator.config, emulator.calibration
    # SAMPLE 0 came before the HELLO was taken: dropped (RESET); the HELLO made tick 1.
    start = readings[0].k
    assert start == 1 and [r.k for r in readings] == list(range(start, start + 400))
    assert link.stats.lost == link.stats.late == link.stats.frame_errors - errors == 0
    # Offline: the same rig and seeded sensor, driven with the duties the device reports.
    description = load_rig('single_wire')
    rig, sensor = description.build(7), description.make_sensor(7)
    full = 1023
    offline = []
    for k in range(readings[-1].k + 1):
        voltage = current = NOT_MEASURED
        if k:
            volts = pwm_fraction(readings[k - start].sample.duty[0]) * cal.supply_voltage
            rig.apply([volts], 0.01)
            voltage = max(0, min(full, round(volts / cal.volts_per_count)))
            current = max(0, min(full, round(rig.current / cal.amps_per_count)))
        measured = sensor.measure(rig.displacement)
        position = max(0, min(full, round((measured - cal.offset_m) / cal.m_per_count)))
        offline.append((position, voltage, current))
    assert [(r.sample.position, r.sample.voltage[0], r.sample.current[0])
            for r in readings] == offline[start:]
    # The duty sequence is the protocol's: 0 until the first command lands, then clamped.
    duties = {r.k: r.sample.duty[0] for r in readings}
    assert duties[1] == duties[2] == 0 and {duties[k] for k in duties if k > 2} == {
        config.max_duty}
    assert all(Status.DUTY_LIMITED in r.status for r in readings if r.k > 2)
    assert not any(Status.HELD in r.status for r in readings)
    # The wire contracted, and the link's calibration gives metres.
    assert readings[-1].position > readings[0].position + 1e-3
    assert readings[-1].position == pytest.approx(
        readings[-1].sample.position * cal.m_per_count + cal.offset_m)


def test_a_wrong_protocol_version_is_refused_with_both_versions():
    with lockstep(version=PROTOCOL_VERSION + 1) as emulator, DeviceLink() as link:
        with pytest.raises(LinkError, match=f'version {PROTOCOL_VERSION + 1}.*speaks '
                                            f'{PROTOCOL_VERSION}'):
            link.open(emulator.path)
        assert not link.is_open


def test_a_line_of_garbage_is_refused_naming_what_came():
    # A device that streams bytes of no frame (another protocol, a wrong baud rate).
    master, slave = os.openpty()
    stop = threading.Event()

    def babble():
        while not stop.wait(0.01):
            os.write(master, bytes(range(1, 40)) + b'\x00\x07\x07\x07\x00')

    thread = threading.Thread(target=babble, daemon=True)
    thread.start()
    try:
        with DeviceLink(handshake_timeout=0.3) as link:
            with pytest.raises(LinkError, match=r'no IDENTIFY .*received \d+ bytes \(01 02 03'
                                                r'.*bad COBS'):
                link.open(os.ttyname(slave))
    finally:
        stop.set()
        thread.join()
        os.close(master)
        os.close(slave)


def test_a_port_that_does_not_exist(tmp_path):
    with pytest.raises(LinkError, match='cannot open'):
        DeviceLink().open(str(tmp_path / 'nothing'))


def test_corrupted_bytes_are_counted_and_the_stream_resynchronises():
    # Realtime: a lost sample does not stall the board (lockstep would wait for its answer).
    config = DeviceConfig(sample_rate_hz=500)
    with Emulator('single_wire', 'realtime', seed=3, config=config) as emulator:
        with DeviceLink(emulator.calibration, silence_timeout=DEATH) as link:
            link.open(emulator.path)
            answer(link, 20, 0)
            emulator.inject(b'\x13\x37 not a frame \x00')
            emulator.corrupt(0.02)
            answer(link, 200, 0)
            emulator.corrupt(0.0)
            answer(link, 20, 0)  # what was in flight
            errors = link.stats.frame_errors
            clean = answer(link, 50, 0)
    stats = link.stats
    assert errors > 0 and stats.skipped_bytes > 0
    assert stats.lost > 0  # the samples whose frames were refused
    # Resynchronised: every frame decodes again (a loaded machine may still skip ticks).
    assert stats.frame_errors == errors
    sequences = [r.sequence for r in clean]
    assert sequences == sorted(set(sequences))


def test_a_device_reset_mid_run_is_detected_and_the_device_greeted_again():
    with lockstep() as emulator, DeviceLink(emulator.calibration, silence_timeout=DEATH) as link:
        link.open(emulator.path)
        before = answer(link, 50, 20000)
        emulator.reset()
        after = answer(link, 60, 20000)
    resets = [r for r in after if r.reset]
    assert len(resets) == 1 and link.stats.resets == 1
    assert Status.RESET in resets[0].status and resets[0].sequence == 0 and resets[0].k == 0
    assert any('device reset detected' in e for e in link.drain_events())
    assert [r.sequence for r in before] == list(range(1, 51))
    tail = after[after.index(resets[0]):]
    assert [r.sequence for r in tail] == list(range(len(tail)))  # restarted, then consecutive
    assert Status.RESET not in tail[-1].status and tail[-1].sample.duty == (20000,)


def test_a_pulled_cable_is_detected_and_a_new_device_reconnected(tmp_path):
    port = tmp_path / 'sma_tty'
    link = DeviceLink(silence_timeout=DEATH)
    with Emulator('single_wire', 'lockstep', link=port,
                  config=DeviceConfig(sample_rate_hz=100)) as emulator:
        link.open(str(port))
        answer(link, 10, 0)
        emulator.pull_cable()
        with pytest.raises(LinkLost, match='device lost'):
            answer(link, 1000, 0)
    assert not link.is_open and link.stats.losses == 1
    assert not port.exists()  # the device is gone
    with pytest.raises(LinkError, match='cannot open'):
        link.reconnect()
    with Emulator('single_wire', 'lockstep', link=port, config=DeviceConfig(sample_rate_hz=100)):
        link.reconnect()
        readings = answer(link, 10, 0)
    link.close()
    assert link.stats.reconnects == 1
    assert Status.RESET not in readings[-1].status


def test_the_device_holds_then_times_out_when_the_host_stalls():
    with lockstep() as emulator, DeviceLink(emulator.calibration, silence_timeout=DEATH) as link:
        link.open(emulator.path)
        answer(link, 10, 20000)
        last = answer(link, 1, 0, stop=lambda r: True)[0]  # not answered: the host stalls
        n = emulator.config.timeout_periods
        emulator.free_run(n + 5)
        stalled = []
        deadline = time.monotonic() + DEATH
        while len(stalled) < n + 5:
            assert time.monotonic() < deadline
            stalled.extend(link.poll(0.5))  # polled, never answered
    j = last.sequence
    flags = {r.sequence - j: r.status for r in stalled}
    duty = {r.sequence - j: r.sample.duty[0] for r in stalled}
    assert Status.HELD not in flags[1] and duty[1] == 20000  # the answer to j-1, on time
    for m in range(2, n + 2):
        assert Status.HELD in flags[m] and Status.TIMEOUT not in flags[m], m
        assert duty[m] == 20000, m
    for m in range(n + 2, n + 6):
        assert Status.TIMEOUT in flags[m] and duty[m] == 0, m


def test_a_sensor_out_of_range_is_flagged():
    with lockstep() as emulator, DeviceLink(emulator.calibration, silence_timeout=DEATH) as link:
        link.open(emulator.path)
        answer(link, 5, 0)
        emulator.sensor_fault('low')
        readings = answer(link, 10, 0)
        emulator.sensor_fault('stuck')
        stuck = answer(link, 10, 30000)
    assert Status.SENSOR_RANGE in readings[-1].status and readings[-1].sample.position == 0
    assert len({r.sample.position for r in stuck[1:]}) == 1


def test_over_current_cuts_until_a_command_of_zero():
    device = Device(DeviceConfig())
    device.tick()
    device.sample(500)
    device.receive(Hello())
    device.receive(Command(0, (20000,)))
    device.tick()
    assert device.duty[0] == 20000
    assert device.measured([500], [901]) == 1 and device.duty[0] == 0
    device.tick()
    assert Status.OVER_CURRENT in device.closed_flags and device.duty[0] == 0  # still cut
    device.sample(500)
    device.receive(Command(1, (0,)))
    device.tick()
    device.sample(500)
    device.receive(Command(2, (20000,)))
    device.tick()
    assert device.duty[0] == 20000


def test_calibration():
    cal = Calibration(m_per_count=1e-5, offset_m=-1e-3, volts_per_count=0.01,
                      amps_per_count=0.001, supply_voltage=4.0)
    assert cal.position(100) == pytest.approx(0.0)
    assert cal.voltage(300) == pytest.approx(3.0) and cal.current(400) == pytest.approx(0.4)
    assert cal.duty(2.0) == 32768 and cal.duty(9.0) == 65535 and cal.duty(-1.0) == 0
    assert cal.duty(float('nan')) == 0
    assert cal.voltage(NOT_MEASURED) != cal.voltage(NOT_MEASURED)  # NaN
    with pytest.raises(ValueError, match='supply_voltage'):
        Calibration(supply_voltage=0.0)


@pytest.mark.parametrize('argv, message', [
    (['--mode', 'fast'], 'invalid choice'),
    (['--rate', '0'], '--rate'),
    (['--corrupt', '2'], '--corrupt'),
    (['--rig', 'no_such_rig'], 'no_such_rig'),
])
def test_bad_arguments(capsys, argv, message):
    assert emulator_cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and err.startswith('emulator: ') and message in err


def test_the_command_line_emulator(tmp_path):
    port = tmp_path / 'sma_tty'
    process = subprocess.Popen(
        [sys.executable, '-m', 'sma_laguerre_control.cli.emulator', '--rig', 'single_wire',
         '--link', str(port), '--mode', 'lockstep', '--rate', '100'],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        process.stdout.readline()
        path = process.stdout.readline().strip()
        assert os.path.realpath(port) == os.path.realpath(path)
        with DeviceLink(silence_timeout=DEATH) as link:
            link.open(str(port))
            assert len(answer(link, 20, 1000)) == 20
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=DEATH) == 0
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert not port.exists()


@pytest.mark.parametrize('catch_up', [False, True])
def test_a_late_realtime_emulator_skips_or_catches_up_the_periods_it_missed(catch_up):
    """
    The emulator's thread held up for 30 ms: periods skipped, or (``catch_up``) sent late.

    Without ``catch_up`` the host sees a gap in the sequence (lost samples); with it, every
    sample, in order, and the late ones count towards no command timeout.
    """
    config = DeviceConfig(sample_rate_hz=1000)
    with Emulator('single_wire', 'realtime', seed=3, config=config,
                  catch_up=catch_up) as emulator:
        with DeviceLink(emulator.calibration, silence_timeout=DEATH) as link:
            link.open(emulator.path)
            answer(link, 20, 20000)
            emulator.at(emulator.ticks + 5, lambda: time.sleep(0.03))  # on its thread
            readings = answer(link, 150, 20000)
    sequences = [r.sequence for r in readings]
    gaps = [b - a for a, b in zip(sequences, sequences[1:]) if b - a != 1]
    if catch_up:
        assert gaps == [] and emulator.skipped == 0, gaps
        assert all(Status.TIMEOUT not in r.status for r in readings)
    else:
        assert max(gaps) >= 25 and emulator.skipped >= 25 and link.stats.lost >= 25, gaps
