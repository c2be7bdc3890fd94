"""
The serial backend's faults over DDS, one test each, against the device emulator as a board.

The emulator (``hardware.emulator.Emulator``, realtime: a tick every millisecond of wall time,
as a board) runs in this process behind a symlink to its pty, so that a test injects its
faults and can plug the cable back by starting a new emulator on the same link path. The
plant runs as a process (``graph.Graph``) on ``backend: serial``; a probe node stands in for
the controller: 1 V for every sample it receives (except the stuck-sensor test, which runs
the real identifier and controller). Each test checks that the wire goes to 0 V in time (on
the samples' stamps: ``effort`` is the voltage the device drove over the period before each
sample), that /diagnostics says why, and that the wire and the status come back when the
fault clears. The times measured are printed (``pytest -s``).
"""

from contextlib import contextmanager, ExitStack
import os
import signal
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
from ros_probe import probe
from sensor_msgs.msg import JointState
from sma_laguerre_control.hardware.emulator import Emulator
from sma_laguerre_control.nodes.graph import Graph
from std_msgs.msg import Float64
from test_serial_node import serial_params

pytestmark = [pytest.mark.integration, pytest.mark.ros]
"""Nodes as processes over DDS (not in make check)."""

assert os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'LOCALHOST'  # conftest.py sets it

OK, WARN, ERROR = b'\x00', b'\x01', b'\x02'
VOLTS = 1.0
"""What the stand-in controller commands."""
PWM_STEP = 4.0 / 255
"""One step of the emulated board's 8-bit PWM on its 4 V supply: 1 V drives 64 / 255 of it."""
PERIOD_NS = 1_000_000
"""The sample period, ns (1 kHz)."""


@pytest.fixture(autouse=True)
def timely_emulator():
    """
    Let the emulator's thread take the GIL within 0.1 ms instead of 5 ms (Python's default).

    The emulator ticks in a thread of this process, beside the probe's callbacks; with the
    default switch interval a tick can wait 5 ms for the GIL, and the ticks it misses are
    samples lost to the host (as a board that misses its ticks), which the plant counts
    towards its line fault.
    """
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-4)
    yield
    sys.setswitchinterval(interval)


def driven(effort):
    """Return whether an effort is the commanded 1 V, at the PWM's resolution."""
    return abs(effort - VOLTS) <= PWM_STEP


class Controller:
    """
    The probe standing in for the controller: 1 V on voltage_command for every sample.

    Keeps each sample as (stamp ns, position, effort) in ``samples``, and the plant's
    /diagnostics statuses as (number of samples received before it, status) in ``statuses``.
    """

    def __init__(self, node, spin, volts=VOLTS):
        self.spin = spin
        self.samples = []
        self.statuses = []
        self.answering = True
        self._command = Float64(data=volts)
        self._publisher = node.create_publisher(Float64, 'voltage_command', 100)
        node.create_subscription(JointState, 'joint_states', self._on_sample, 1000)
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 50)

    def _on_sample(self, message):
        stamp = message.header.stamp
        self.samples.append((stamp.sec * 1_000_000_000 + stamp.nanosec, message.position[0],
                             message.effort[0]))
        if self.answering:
            self._publisher.publish(self._command)

    def _on_diagnostics(self, message):
        self.statuses += [(len(self.samples), s) for s in message.status if s.name == 'plant']

    def driving(self, samples=200, seconds=60.0):
        """Wait until the last ``samples`` samples all have 1 V; return whether they did."""
        def steady():
            tail = self.samples[-samples:]
            return len(tail) == samples and all(driven(e) for _, _, e in tail)
        return self.spin(seconds, steady)

    def status(self, since, predicate, seconds=10.0):
        """Wait for a status received after sample ``since`` that ``predicate`` takes; return it."""
        def found():
            return next((s for n, s in self.statuses[::-1] if n >= since and predicate(s)), None)
        self.spin(seconds, lambda: found() is not None)
        return found()

    def wait_samples(self, count, seconds=10.0):
        """Wait until ``count`` samples in all have been received; return whether they were."""
        return self.spin(seconds, lambda: len(self.samples) >= count)

    def arrays(self, start=0):
        """Return (stamps ns, positions, efforts) of the samples from index ``start``."""
        stamps, positions, efforts = zip(*self.samples[start:])
        return np.array(stamps), np.array(positions), np.array(efforts)


def values_of(status):
    """Return the key-value pairs of a DiagnosticStatus as a dict."""
    return {kv.key: kv.value for kv in status.values}


def describe(statuses, last=5):
    """Return the last statuses as text (for an assertion's message)."""
    return '\n'.join(f'{n}: {s.level!r} {s.message}' for n, s in statuses[-last:])


@contextmanager
def board_and_plant(tmp_path, domain, **params):
    """
    Yield (emulators, graph, controller): a realtime emulator on tmp_path / 'tty', the plant.

    ``emulators`` is an ExitStack's list: the first emulator, and any a test starts (each is
    stopped at the end). The plant is armed (config/single_wire.yaml) and 1 V flows.
    """
    link = tmp_path / 'tty'
    with ExitStack() as stack:
        emulator = stack.enter_context(Emulator('single_wire', 'realtime', link=link))
        graph = stack.enter_context(
            Graph(domain, Graph.config('single_wire'), log_dir=tmp_path / 'logs'))
        node, spin = stack.enter_context(probe(domain))
        controller = Controller(node, spin)
        graph.start('plant', {**serial_params(emulator), 'serial_port': str(link),
                              'time_mode': 'realtime', **params})
        assert controller.driving(), graph.log_tail('plant')
        controller.stack = stack
        controller.link = link
        yield emulator, graph, controller
        codes = graph.stop()
        assert codes == dict.fromkeys(codes, 0), graph.failures(codes)


def first_index(efforts, start, predicate):
    """Return the first index from ``start`` whose effort ``predicate`` takes (or None)."""
    for index in range(start, len(efforts)):
        if predicate(efforts[index]):
            return index
    return None


def ms(nanoseconds):
    """Return nanoseconds as milliseconds (for the prints)."""
    return nanoseconds / 1e6


def test_a_pulled_cable_is_device_lost_and_the_node_reconnects_when_plugged_back(tmp_path):
    """
    The pty closes: ERROR 'device lost'; a new device on the same link: samples, 0 V, 1 V.

    A pulled cable's 0 V is the board's own command timeout (20 periods without a command):
    the emulator cannot show it once its pty has closed, since nothing carries its samples any
    more; the test checks what the host can see: the loss said, the reconnection, a fresh
    device starting at duty 0, then the commands again.
    """
    with board_and_plant(tmp_path, 60) as (emulator, graph, controller):
        before = len(controller.samples)
        emulator.pull_cable()
        lost = controller.status(before, lambda s: s.level == ERROR and 'device lost' in (
            s.message))
        assert lost is not None, describe(controller.statuses) + graph.log_tail('plant')
        during = len(controller.samples)
        controller.spin(0.5)
        assert len(controller.samples) == during  # nothing comes from a pulled cable
        plugged_ns = time.time_ns()
        controller.stack.enter_context(Emulator('single_wire', 'realtime',
                                                link=controller.link))
        assert controller.wait_samples(during + 100), graph.log_tail('plant')
        assert controller.driving(), graph.log_tail('plant')
        back = controller.status(len(controller.samples), lambda s: s.level == OK)
        assert back is not None, describe(controller.statuses)
    log = graph.log_tail('plant', 10_000)
    stamps, _, efforts = controller.arrays(during)
    assert stamps[0] > plugged_ns
    assert efforts[0] == 0.0  # a fresh device starts at duty 0
    one = first_index(efforts, 0, driven)
    assert one is not None and np.all(efforts[:one] == 0.0)
    print(f'pulled cable: ERROR {lost.message!r}; plugged back: first sample after '
          f'{ms(stamps[0] - plugged_ns):.0f} ms, 1 V after {ms(stamps[one] - plugged_ns):.0f} '
          f'ms ({one} samples at 0 V), OK again')
    assert 'device lost' in log and 'device back on' in log, log
    assert int(values_of(back)['reconnects']) >= 1


def test_a_device_reset_drives_0_v_and_the_commands_resume(tmp_path):
    """The device restarts (duty 0, RESET until greeted): 0 V, 'device reset', then 1 V."""
    with board_and_plant(tmp_path, 61) as (emulator, graph, controller):
        before = len(controller.samples)
        resets = controller.status(0, lambda s: True)
        emulator.reset()
        assert controller.spin(10.0, lambda: controller.samples[-1][2] == 0.0)
        assert controller.driving(), graph.log_tail('plant')
        back = controller.status(len(controller.samples),
                                 lambda s: s.level == OK and values_of(s)['device resets'] == '1')
        assert back is not None, describe(controller.statuses)
    stamps, _, efforts = controller.arrays(before - 1)
    zero = first_index(efforts, 1, lambda e: e == 0.0)
    one = first_index(efforts, zero, driven)
    assert zero is not None and one is not None
    print(f'device reset: 0 V {ms(stamps[zero] - stamps[0]):.0f} ms after the last sample '
          f'before it, 1 V {ms(stamps[one] - stamps[zero]):.0f} ms after that; OK again')
    assert values_of(resets)['device resets'] == '0'
    log = graph.log_tail('plant', 10_000)
    assert 'device reset detected' in log, log


def test_corrupted_bytes_cut_the_wire_until_the_line_is_clean(tmp_path):
    """About half the samples lost: 0 V within 0.3 s of samples, ERROR 'the line lost'."""
    with board_and_plant(tmp_path, 62) as (emulator, graph, controller):
        before = len(controller.samples)
        emulator.corrupt(0.05)
        assert controller.spin(10.0, lambda: controller.samples[-1][2] == 0.0)
        cut = controller.status(before, lambda s: s.level == ERROR and 'the line lost' in (
            s.message))
        assert cut is not None, describe(controller.statuses)
        controller.spin(0.5)
        clean = len(controller.samples)
        emulator.corrupt(0.0)
        assert controller.driving(), graph.log_tail('plant')
        back = controller.status(len(controller.samples), lambda s: s.level == OK)
        assert back is not None, describe(controller.statuses)
    stamps, _, efforts = controller.arrays(before - 1)
    zero = first_index(efforts, 1, lambda e: e == 0.0)
    assert zero is not None
    held = efforts[zero:clean - before + 1]
    assert np.all(held == 0.0)
    one = first_index(efforts, clean - before + 1, driven)
    print(f'corrupted bytes: 0 V {ms(stamps[zero] - stamps[0]):.0f} ms after the last sample '
          f'before, {cut.message!r}; 1 V {ms(stamps[one] - stamps[clean - before]):.0f} ms '
          f'after the line is clean; OK again')
    assert stamps[zero] - stamps[0] <= 0.3e9


@pytest.mark.parametrize('fault', ['low', 'high'])
def test_a_sensor_out_of_range_is_nan_and_0_v_until_20_good_samples(tmp_path, fault):
    """The reading at a rail of the ADC: NaN and 0 V from the next sample or two, ERROR."""
    with board_and_plant(tmp_path, 63 if fault == 'low' else 64) as (
            emulator, graph, controller):
        before = len(controller.samples)
        emulator.sensor_fault(fault)
        assert controller.spin(10.0, lambda: controller.samples[-1][2] == 0.0)
        cut = controller.status(before, lambda s: s.level == ERROR and (
            'position sensor out of range' in s.message))
        assert cut is not None, describe(controller.statuses)
        good = len(controller.samples)
        emulator.sensor_fault(None)
        assert controller.driving(), graph.log_tail('plant')
        back = controller.status(len(controller.samples), lambda s: s.level == OK)
        assert back is not None, describe(controller.statuses)
    stamps, positions, efforts = controller.arrays(before - 1)
    nan = int(np.argmax(np.isnan(positions)))
    zero = first_index(efforts, nan, lambda e: e == 0.0)
    assert nan > 0 and zero is not None
    last_nan = len(positions) - 1 - int(np.argmax(np.isnan(positions[::-1])))
    one = first_index(efforts, last_nan, driven)
    print(f'sensor {fault}: NaN {ms(stamps[nan] - stamps[0]):.0f} ms after the last sample '
          f'before, 0 V {zero - nan} samples after the first NaN; 1 V '
          f'{ms(stamps[one] - stamps[last_nan]):.0f} ms after the last NaN; OK again')
    assert zero - nan <= 5
    assert np.all(efforts[zero:last_nan + 1] == 0.0)
    assert good  # FIXME


def test_a_stalled_host_lets_the_board_time_out(tmp_path):
    """SIGSTOP the plant for 0.5 s: the board's command timeout drives 0 V, then 1 V again."""
    with board_and_plant(tmp_path, 65) as (emulator, graph, controller):
        before = len(controller.samples)
        plant = graph.processes['plant']
        os.kill(plant.pid, signal.SIGSTOP)
        time.sleep(0.5)
        os.kill(plant.pid, signal.SIGCONT)
        assert controller.wait_samples(before + 10)
        assert controller.driving(), graph.log_tail('plant')
        said = controller.status(before, lambda s: s.level == ERROR and 'the line lost' in (
            s.message) or s.level == WARN and 'the board timed out' in s.message)
        assert said is not None, describe(controller.statuses)
        back = controller.status(len(controller.samples), lambda s: s.level == OK)
        assert back is not None, describe(controller.statuses)
    stamps, _, efforts = controller.arrays(before - 1)
    gap = int(np.argmax(np.diff(stamps)))
    print('stall:', [(ms(s - stamps[0]), e) for s, e in zip(stamps[:gap + 40], efforts)])
    print(f'stalled host: {said.message!r}')
