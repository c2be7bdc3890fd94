"""
The serial backend's faults over DDS, one test each, against the device emulator as a board.

The emulator (``hardware.emulator.Emulator``, realtime: a tick every millisecond of wall time,
as a board) runs in this process behind a symlink to its pty, so that a test injects its
faults, and plugs the cable back by starting a new emulator on the same link path. The plant
runs as a process (``graph.Graph``) on ``backend: serial``, armed (config/single_wire.yaml); a
probe node stands in for the controller: 1 V for every sample it receives (the stuck-sensor
test runs the real identifier and controller instead). Each test checks that the wire goes to
0 V in time, on the samples' stamps (``effort`` is the voltage the device drove over the
period before each sample, so 0 V shows as effort 0 in the samples after the fault), that
/diagnostics says why, and that the wire and the status come back when the fault clears. The
times measured are printed (``pytest -s``).
"""

from contextlib import contextmanager, ExitStack
from dataclasses import replace
import os
import signal
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from helpers import serial_params
import numpy as np
import pytest
from ros_probe import probe
from sensor_msgs.msg import JointState
from sma_laguerre_control.contract import joint_state_first
from sma_laguerre_control.core.sample_guard import FAULT, for_rig, SampleGuard
from sma_laguerre_control.hardware.emulator import Emulator
from sma_laguerre_control.nodes.graph import Graph
from sma_laguerre_control.nodes.process import realtime_scheduling
from std_msgs.msg import Float64

pytestmark = [pytest.mark.integration, pytest.mark.ros]
"""Nodes as processes over DDS (not in make check)."""

assert os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'LOCALHOST'  # conftest.py sets it

OK, WARN, ERROR = b'\x00', b'\x01', b'\x02'
VOLTS = 1.0
"""What the stand-in controller commands."""
PWM_STEP = 4.0 / 255
"""One step of the emulated board's 8-bit PWM on its 4 V supply (1 V drives 64 / 255 of it)."""
MS = 1_000_000
"""A millisecond in ns: the sample period (1 kHz)."""
BACK = ((OK,), (WARN, 'the board timed out'))
"""
The plant's status once a fault has cleared: OK, or the WARN of a board that timed out within
the last second. On a loaded machine (two CPU-bound processes beside the test) the host's
answer came later than the board's 20 periods at least once a second, for a while, after the
fault had gone and the commands were back on the wire; that WARN is the load's, not the
fault's, and it is what a user sees on such a machine.
"""
REFERENCE = 2.005e-3
"""The stuck-sensor test's reference, m: 2 mm, half-way between two readings (10 um each)."""


@pytest.fixture(autouse=True)
def timely_emulator():
    """
    Let the emulator's thread take the GIL within 0.1 ms instead of 5 ms (Python's default).

    The emulator ticks in a thread of this process, beside the probe's callbacks. The ticks it
    misses are samples lost to the host, as those of a board that missed its ticks, and the
    plant counts them towards its line fault (more than 20 % of a block of 100).
    """
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-4)
    yield
    sys.setswitchinterval(interval)


def board(link):
    """
    Return a started realtime emulator of rig A on ``link``, its thread ahead of the others.

    A board has a processor of its own; the emulator shares this machine with the nodes, so
    its thread asks for the realtime scheduler (SCHED_FIFO 60, as the plant's realtime thread
    has it), else a higher priority (nice -10); neither without the right to. When it comes
    late all the same, it sends the samples of the periods it missed (``catch_up``): a board
    does not miss its ticks. Skipped, they would be samples lost on the line to the plant: on
    a busy host they come in bursts that make the plant cut the wire for a line fault no
    test injected.
    """
    emulator = Emulator('single_wire', 'realtime', link=link, catch_up=True)
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)  # on Linux, this thread's
    nice = os.getpriority(os.PRIO_PROCESS, 0)
    _, refused = realtime_scheduling(60)  # the plant's own call; the thread inherits it
    if refused:
        try:
            os.setpriority(os.PRIO_PROCESS, 0, -10)
        except OSError:
            pass
    try:
        return emulator.start()
    finally:
        os.sched_setscheduler(0, policy, param)
        os.setpriority(os.PRIO_PROCESS, 0, nice)


def driven(effort):
    """Return whether an effort is the commanded 1 V, at the PWM's resolution."""
    return abs(effort - VOLTS) <= PWM_STEP


class Probe:
    """
    The test's node: keeps each sample, every /diagnostics status, and may answer with 1 V.

    ``samples``: (stamp ns, position, effort) of each joint_states received; ``statuses``:
    (number of samples received before it, DiagnosticStatus). With ``answer`` it stands in
    for the controller: 1 V on voltage_command for every sample.
    """

    def __init__(self, node, spin, answer=True):
        self.node = node
        self.spin = spin
        self.samples = []
        self.statuses = []
        self.answer = answer
        self._command = Float64(data=VOLTS)
        if answer:
            self._publisher = node.create_publisher(Float64, 'voltage_command', 100)
        # raw: the probe shares this process's GIL with the emulator's ticks (joint_state_first
        # gives what deserialising gives, to the bit: test_contract)
        node.create_subscription(JointState, 'joint_states', self._on_sample, 1000, raw=True)
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 50)

    def _on_sample(self, data):
        sec, nanosec, position, effort = joint_state_first(data)
        self.samples.append((sec * 1_000_000_000 + nanosec, position, effort))
        if self.answer:
            self._publisher.publish(self._command)

    def _on_diagnostics(self, message):
        self.statuses += [(len(self.samples), s) for s in message.status]

    def mark(self):
        """Return (number of samples so far, stamp of the last one, ns)."""
        return len(self.samples), self.samples[-1][0]

    def driving(self, samples=200, seconds=60.0):
        """Wait until the last ``samples`` samples all had 1 V; return whether they did."""
        def steady():
            tail = self.samples[-samples:]
            return len(tail) == samples and all(driven(e) for _, _, e in tail)
        return self.spin(seconds, steady)

    def until_sample(self, predicate, seconds=10.0):
        """Wait until the newest sample (stamp, position, effort) is one ``predicate`` takes."""
        return self.spin(seconds, lambda: bool(self.samples) and predicate(*self.samples[-1]))

    def status(self, name, since, *matches, seconds=10.0):
        """
        Wait for a status of node ``name`` received after sample ``since``; return it or None.

        It must be one of ``matches``: (level, words that all appear in its message).
        """
        def found():
            return next((s for n, s in self.statuses if n >= since and s.name == name and any(
                s.level == level and all(w in s.message for w in words)
                for level, *words in matches)), None)
        self.spin(seconds, lambda: found() is not None)
        return found()

    def arrays(self, start=0):
        """Return (stamps ns, positions, efforts) of the samples from index ``start``."""
        stamps, positions, efforts = zip(*self.samples[start:])
        return np.array(stamps), np.array(positions), np.array(efforts)

    def history(self, name, last=6):
        """Return the last statuses of node ``name`` as text (for an assertion's message)."""
        mine = [(n, s) for n, s in self.statuses if s.name == name]
        return '\n'.join(f'after {n} samples: {s.level!r} {s.message}' for n, s in mine[-last:])


def values_of(status):
    """Return the key-value pairs of a DiagnosticStatus as a dict."""
    return {kv.key: kv.value for kv in status.values}


def stuck_summary(test_probe, start, since='since the fault'):
    """Return the readings and inputs since sample ``start`` as text (for a message)."""
    _, positions, efforts = test_probe.arrays(start)
    return (f'{since}: {positions.size} samples, readings '
            f'{sorted({float(y) for y in positions[-2000:]})} m in the last 2000, input '
            f'{efforts.min():.3f}..{efforts.max():.3f} V ({efforts[-1]:.3f} V last)\n')


def zero_from(efforts, start, end):
    """Return the index in [start, end] from which every effort before ``end`` is 0 V."""
    driven_then = np.flatnonzero(efforts[start:end] != 0.0)
    return start + (int(driven_then[-1]) + 1 if driven_then.size else 0)


def again(status):
    """Return how a status of ``BACK`` reads in the prints."""
    return 'OK again' if status.level == OK else f'again {status.message!r}'


def first(values, start, predicate):
    """Return the first index from ``start`` whose value ``predicate`` takes (None: none)."""
    return next((i for i in range(start, len(values)) if predicate(values[i])), None)


def ms(nanoseconds):
    """Return nanoseconds in milliseconds (for the prints)."""
    return nanoseconds / MS


@contextmanager
def board_and_plant(tmp_path, domain, answer=True, nodes=()):
    """
    Yield (emulator, graph, probe): a board on tmp_path / 'tty', the plant on it, and the probe.

    ``nodes`` are started before the plant (with the rig's config). Once the plant runs, the
    probe waits for 200 samples in a row at 1 V when it answers them (the wire is driven).
    ``probe.stack`` takes any other emulator a test starts (``probe.link``: the link path), so
    that it is stopped at the end.
    """
    link = tmp_path / 'tty'
    with ExitStack() as stack:
        emulator = board(link)
        stack.callback(emulator.stop)
        graph = stack.enter_context(
            Graph(domain, Graph.config('single_wire'), log_dir=tmp_path / 'logs'))
        node, spin = stack.enter_context(probe(domain, events=True))  # (beside the emulator)
        test_probe = Probe(node, spin, answer)
        test_probe.stack, test_probe.link = stack, link
        for name in nodes:  # the guard's stuck_time of config/serial.yaml (README, faults)
            graph.start(name, {'stuck_time': 2.0})
        graph.start('plant', {**serial_params(emulator), 'serial_port': str(link),
                              'time_mode': 'realtime'})
        if answer:
            assert test_probe.driving(), graph.log_tail('plant')
        else:
            assert test_probe.spin(60.0, lambda: len(test_probe.samples) > 100), (
                graph.log_tail('plant'))
        yield emulator, graph, test_probe
        codes = graph.stop()
        assert codes == dict.fromkeys(codes, 0), graph.failures(codes)


def test_a_pulled_cable_is_device_lost_and_the_node_reconnects_when_plugged_back(tmp_path):
    """
    The pty closes: ERROR 'device lost'; a new device on the same link: samples, 0 V, 1 V.

    A pulled cable's 0 V is the board's own command timeout (20 periods without a command),
    which the emulator cannot show once its pty has closed: nothing carries its samples any
    more. What the host can see is checked: the loss said, no sample while the cable is out,
    the reconnection, a fresh device starting at duty 0, then the commands on the wire again,
    the count going on (stamps never go back).
    """
    with board_and_plant(tmp_path, 60) as (emulator, graph, test_probe):
        start, _ = test_probe.mark()
        pulled_ns = time.time_ns()
        emulator.pull_cable()
        lost = test_probe.status('plant', start, (ERROR, 'device lost'))
        assert lost is not None, test_probe.history('plant') + graph.log_tail('plant')
        test_probe.spin(0.3)
        out = len(test_probe.samples)
        test_probe.spin(0.3)
        assert len(test_probe.samples) == out  # nothing comes through a pulled cable
        plugged_ns = time.time_ns()
        test_probe.stack.callback(board(test_probe.link).stop)
        assert test_probe.driving(), graph.log_tail('plant')
        back = test_probe.status('plant', len(test_probe.samples), *BACK, seconds=20.0)
        assert back is not None, test_probe.history('plant')
    stamps, _, efforts = test_probe.arrays()
    assert np.all(np.diff(stamps) > 0), 'a sample published again, or stamps going back'
    # What came in after the loss was said was on its way before the pull: stamped (the board's
    # time, anchored on the host's clock at the first sample) before it, give or take the
    # anchor's latency. (17 samples came in after the status on a slow host.)
    assert stamps[out - 1] <= pulled_ns + 50 * MS, ms(stamps[out - 1] - pulled_ns)
    stamps, efforts = stamps[out:], efforts[out:]
    assert stamps[0] > plugged_ns  # the new device's (the stamps are wall-clock time)
    one = first(efforts, 0, driven)
    assert one is not None, 'no sample at 1 V from the new device'
    assert efforts[0] == 0.0 and np.all(efforts[:one] == 0.0)  # a fresh device: duty 0
    print(f'pulled cable: {lost.message!r}; plugged back: the first sample '
          f'{ms(stamps[0] - plugged_ns):.0f} ms after, {one} at 0 V, 1 V '
          f'{ms(stamps[one] - plugged_ns):.0f} ms after; {again(back)}')
    assert int(values_of(back)['reconnects']) >= 1 and values_of(back)['connected'] == 'True'
    log = graph.log_tail('plant', 10_000)
    assert 'device lost' in log and 'device back on' in log, log


def test_a_device_reset_drives_0_v_and_the_commands_resume(tmp_path):
    """The device restarts (duty 0, RESET until greeted): 0 V at once, 'device reset', 1 V."""
    with board_and_plant(tmp_path, 61) as (emulator, graph, test_probe):
        start, before_ns = test_probe.mark()
        emulator.reset()
        assert test_probe.until_sample(lambda stamp, y, u: u == 0.0)
        assert test_probe.driving(), graph.log_tail('plant')
        back = test_probe.status('plant', len(test_probe.samples), *BACK, seconds=20.0)
        assert back is not None, test_probe.history('plant')
    stamps, _, efforts = test_probe.arrays(start)
    zero = first(efforts, 0, lambda u: u == 0.0)
    one = first(efforts, zero, driven)
    print(f'device reset: 0 V {ms(stamps[zero] - before_ns):.0f} ms after the last sample '
          f'before it, 1 V {ms(stamps[one] - stamps[zero]):.0f} ms after that; {again(back)}')
    assert 0 < stamps[zero] - before_ns <= 100 * MS
    assert np.all(np.diff(test_probe.arrays()[0]) > 0)  # the stamps go on across the reset
    assert values_of(back)['device resets'] == '1'  # the device's count of resets
    log = graph.log_tail('plant', 10_000)
    assert 'device reset detected' in log, log


def test_corrupted_bytes_cut_the_wire_until_the_line_is_clean(tmp_path):
    """About half the sample frames lost: 0 V within 0.3 s of samples, ERROR 'the line lost'."""
    with board_and_plant(tmp_path, 62) as (emulator, graph, test_probe):
        start, before_ns = test_probe.mark()
        emulator.corrupt(0.05)
        assert test_probe.until_sample(lambda stamp, y, u: u == 0.0)
        cut = test_probe.status('plant', start, (ERROR, 'the line lost'))
        assert cut is not None, test_probe.history('plant')
        test_probe.spin(0.3)
        clean, clean_ns = test_probe.mark()
        emulator.corrupt(0.0)
        assert test_probe.driving(), graph.log_tail('plant')
        back = test_probe.status('plant', len(test_probe.samples), *BACK, seconds=20.0)
        assert back is not None, test_probe.history('plant')
    stamps, _, efforts = test_probe.arrays()
    # 0 V for as long as the line loses samples: from the start of the last run of 0 V before
    # the line is clean. (Not from the first 0 V: the board's own timeout may zero a sample or
    # two, and the host's next command drive it again, before the host declares the line lost;
    # seen once in a full run.)
    zero = zero_from(efforts, start, clean)
    one = first(efforts, clean, driven)
    print(f'corrupted bytes: 0 V {ms(stamps[zero] - before_ns):.0f} ms after the last sample '
          f'before, {cut.message!r}; 1 V {ms(stamps[one] - clean_ns):.0f} ms after the line '
          f'was clean; {again(back)}')
    assert stamps[zero] - before_ns <= 300 * MS
    assert stamps[clean - 1] - stamps[zero] >= 250 * MS  # through the 0.3 s waited, at least
    assert int(values_of(back)['line faults']) >= 1


@pytest.mark.parametrize('fault', ['low', 'high'])
def test_a_sensor_out_of_range_is_nan_and_0_v_until_20_good_samples(tmp_path, fault):
    """The reading at a rail of the ADC: NaN, 0 V from the next sample or two, ERROR; back."""
    with board_and_plant(tmp_path, 63 if fault == 'low' else 64) as (
            emulator, graph, test_probe):
        start, before_ns = test_probe.mark()
        emulator.sensor_fault(fault)
        assert test_probe.until_sample(lambda stamp, y, u: np.isnan(y) and u == 0.0)
        cut = test_probe.status('plant', start, (ERROR, 'position sensor out of range'))
        assert cut is not None, test_probe.history('plant')
        clean, _ = test_probe.mark()
        emulator.sensor_fault(None)
        assert test_probe.driving(), graph.log_tail('plant')
        back = test_probe.status('plant', len(test_probe.samples), *BACK, seconds=20.0)
        assert back is not None, test_probe.history('plant')
    stamps, positions, efforts = test_probe.arrays()
    nan = first(positions, start, np.isnan)
    zero = first(efforts, nan, lambda u: u == 0.0)
    last_nan = first(positions, clean, np.isfinite) - 1
    one = first(efforts, last_nan, driven)
    print(f'sensor {fault}: NaN {ms(stamps[nan] - before_ns):.0f} ms after the last sample '
          f'before, 0 V {ms(stamps[zero] - stamps[nan]):.0f} ms after the first NaN; 1 V '
          f'{ms(stamps[one] - stamps[last_nan]):.0f} ms after the last NaN; {again(back)}')
    assert np.all(np.isfinite(positions[:nan])) and np.all(np.isnan(positions[nan:last_nan + 1]))
    # By the plant's answer to the NaN sample: 3-11 ms seen, 21 ms once on a slow host (the
    # plant behind the board by a few samples, answering older ones with 1 V meanwhile)
    assert stamps[zero] - stamps[nan] <= 50 * MS
    assert np.all(efforts[zero:one] == 0.0)
    # 20 readings in range before the commands reach the wire again (then one period more)
    assert stamps[one] - stamps[last_nan] >= 20 * MS
    assert int(values_of(back)['sensor faults']) == 1


def test_a_stalled_host_lets_the_board_time_out(tmp_path):
    """
    The plant stopped (SIGSTOP) for 0.5 s: the board's command timeout drives 0 V; 1 V after.

    The board holds the last command for 20 periods, then drives 0 V. The samples of the stall
    reach the node after it (the pty keeps them) and it publishes those it can (427 to 479 of
    the 500 seen): stamped inside the stall, they show the board's last 1 V periods, then 0 V
    to its end. The board's own record (taken on the emulator's thread at each tick) gives
    the periods.
    """
    with board_and_plant(tmp_path, 65) as (emulator, graph, test_probe):
        device, ticks = emulator.device, []

        def record():  # on the emulator's thread, once each sample is sent
            ticks.append((time.monotonic(), device.closed_duty[0], len(emulator.received),
                          device.sequence, emulator.caught_up))
            if len(ticks) < 1500:
                emulator.at(emulator.ticks + 1, record)

        assert test_probe.driving(100)  # 1 V: what the board will hold
        emulator.at(emulator.ticks + 1, record)
        test_probe.spin(0.03)
        start, _ = test_probe.mark()
        plant = graph.processes['plant']
        stopped = time.monotonic()
        os.kill(plant.pid, signal.SIGSTOP)
        test_probe.spin(0.5)  # what the plant published before it stopped comes in
        stall, _ = test_probe.mark()  # the samples from here on were published after it
        resumed = time.monotonic()
        os.kill(plant.pid, signal.SIGCONT)
        assert test_probe.driving(), graph.log_tail('plant')
        said = test_probe.status('plant', start, (WARN, 'the board timed out'),
                                 (ERROR, 'the line lost'))
        assert said is not None, test_probe.history('plant')
        # The board's timeout is this test's fault: its WARN says "within the last second", so
        # a status of BACK counts from 1.5 s after the resume (a later WARN is the load's)
        test_probe.spin(1.5)
        back = test_probe.status('plant', len(test_probe.samples), *BACK, seconds=20.0)
        assert back is not None, test_probe.history('plant')
    # The board's view: the longest run of ticks without a message from the host is the stall
    # (the sequence counts the periods: a late emulator catching up sends several samples
    # before this record's next request is served, so a record may stand for several ticks;
    # the periods it sent late count towards no command timeout, Emulator.catch_up)
    times, duties, heard, sequences, late = (np.array(column) for column in zip(*ticks))
    bounds = np.concatenate(([0], np.flatnonzero(np.diff(heard)) + 1, [heard.size]))
    run = int(np.argmax(np.diff(bounds)))
    taken, heard_again = bounds[run], bounds[run + 1]  # the ticks after each message
    zero = first(duties, taken, lambda duty: duty == 0)
    on = first(duties, heard_again, lambda duty: duty > 0)
    timeout = emulator.config.timeout_periods
    # The host's view: the samples published after the stall, from the last one before it
    stamps, _, efforts = test_probe.arrays(stall - 1)
    since = stamps - stamps[0]
    inside = (since > 25 * MS) & (since <= (resumed - stopped) * 1e9)
    held = int(sequences[zero] - sequences[taken]) & 0xFFFF  # periods, from the last message
    caught = int(late[zero] - late[taken])  # of which sent late: they may or may not count
    print(f'stalled host: the board held the last command for {held - 2} more periods,'
          f' 0 V in its sample {1e3 * (times[zero] - times[taken]):.0f} ms after that command; '
          f'{np.count_nonzero(inside)} sample(s) published stamped inside the stall (from '
          f'{ms(since[inside].min()) if inside.any() else 0:.0f} to '
          f'{ms(since[inside].max()) if inside.any() else 0:.0f} ms), effort '
          f'{sorted({float(u) for u in efforts[inside]})} V; 1 V '
          f'{1e3 * (times[on] - resumed):.0f} ms after the resume; {said.message!r}; '
          f'{again(back)}')
    runs = [(f'{times[a] - stopped:+.3f} s', int(b - a)) for a, b in zip(bounds[:-1], bounds[1:])
            if b - a > 5]
    assert taken > 0 and times[taken] < stopped + 0.05 and times[heard_again] > resumed, (
        f'runs of ticks without a message (start from the stop, ticks): {runs}; '
        f'{len(ticks)} ticks recorded from {times[0] - stopped:+.3f} s to '
        f'{times[-1] - stopped:+.3f} s; resumed {resumed - stopped:+.3f} s')
    # The periods of the firmware's rule, exactly when the emulator kept time; a record taken
    # after a catch-up reads the counters after it, so then only within what it caught up
    assert timeout + 2 <= held <= timeout + 2 + caught, (held, caught)
    assert np.all(duties[taken:zero] > 0) and np.all(duties[zero:heard_again] == 0)
    # Published stamped inside the stall: the board's last 1 V periods, then 0 V to the end of
    # the stall, never 1 V again before the host is back. (Not "0 V from 25 ms on": that holds
    # only if the plant was current when it stopped; on a slow host it was a few samples
    # behind the board, which then held the command for 20 periods from a later sample on.)
    stalled = efforts[inside]
    assert stalled.size and stalled[-1] == 0.0 and np.all(np.diff(stalled) <= 0.0), stalled


def test_a_stuck_sensor_is_caught_by_the_controllers_guard(tmp_path):
    """
    The reading frozen at its last value: the device cannot tell, the controller's guard can.

    The whole loop in realtime (identifier, controller, the plant on the board) tracks 2 mm.
    The guard (core/sample_guard.py) declares a sensor fault once the measurement has been
    bit-identical for stuck_time (2 s, config/serial.yaml) while the input moved by stuck_input
    (0.5 V): the controller then commands its safe 0 V (effort 0 on the wire) and says so on
    /diagnostics; once the reading moves again, the commands come back.

    The guard needs the input to move while the reading is stuck. In this realtime loop the
    input does not rest while tracking: it swings between 0 and 3 V within half a second
    (the 10 um sensor, the loop's latency), so where it is when the sensor sticks is chance.
    A sensor stuck above the reference with the input near 0 V leaves it at 0 V, one stuck
    below it with the input near 3 V at 3 V: the guard does not see either (README, faults;
    the plant's over-temperature trip covers the second). Two runs in six failed that way
    when the test only held the reference. The test therefore does what a user does next
    when the wire stops answering: it asks for 0.5 mm less for 1 s, then 0.5 mm more. The
    input goes to both of its limits while the reading stays where it stuck, and the guard
    must declare the fault within stuck_time of samples of the sticking.
    """
    with board_and_plant(tmp_path, 66, answer=False, nodes=('identifier', 'controller')) as (
            emulator, graph, test_probe):
        reference = test_probe.node.create_publisher(Float64, 'reference', 10)

        def track(seconds, until, value=REFERENCE):
            """Publish ``value`` every 0.1 s (as ros2 topic pub) until ``until``."""
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                reference.publish(Float64(data=value))
                if test_probe.spin(0.1, until):
                    return True
            return False

        def tracking():
            """Return whether the last 0.5 s were within 0.25 mm of 2 mm (the loop closed)."""
            tail = test_probe.samples[-500:]
            return len(tail) == 500 and all(abs(y - REFERENCE) < 0.25e-3 for _, y, _ in tail)

        def faulted():
            """Return whether the controller said 'sensor fault' since the fault began."""
            return test_probe.status('controller', start, (ERROR, 'sensor fault'),
                                     seconds=0.0) is not None

        assert track(40.0, tracking), (
            stuck_summary(test_probe, len(test_probe.samples) - 2000, 'the last 2 s')
            + test_probe.history('controller') + test_probe.history('plant'))
        start, before_ns = test_probe.mark()
        emulator.sensor_fault('stuck')
        fault = None
        if (track(1.0, faulted, REFERENCE - 0.5e-3)
                or track(15.0, faulted, REFERENCE + 0.5e-3)):
            fault = test_probe.status('controller', start, (ERROR, 'sensor fault'))
        assert fault is not None, (stuck_summary(test_probe, start) + test_probe.history(
            'controller') + graph.log_tail('controller'))
        track(0.3, lambda: False)  # the safe command holds
        clean, clean_ns = test_probe.mark()
        emulator.sensor_fault(None)
        assert track(15.0, lambda: test_probe.samples[-1][2] > 0.0), (
            test_probe.history('controller'))
        back = None
        if track(15.0, lambda: test_probe.status('controller', clean, (OK,), seconds=0.0)):
            back = test_probe.status('controller', clean, (OK,))
        assert back is not None, test_probe.history('controller')
    # The controller's guard, replayed on the same samples: where it declared the fault
    guard, declared, reason = SampleGuard(replace(for_rig('single_wire'), stuck_time=2.0),
                                          1e-3), None, ''
    previous = None
    for index, (stamp, y, u) in enumerate(test_probe.samples):
        if stamp == previous:
            continue  # a repeated sample: the controller answers it again, judges it once
        previous = stamp
        if guard.check(y, u) == FAULT and declared is None and index >= start:
            declared, reason = index, guard.reason
    assert declared is not None, 'the guard, replayed on the samples, declares no fault'
    stamps, positions, efforts = test_probe.arrays()
    published = (declared - start) / ((stamps[declared] - stamps[start]) / MS)
    # The safe command on the wire: from the start of the last run of 0 V before the fault
    # ends (the input also touches 0 V before the guard declares, so not the first 0 V)
    zero = zero_from(efforts, declared, clean)
    on = first(efforts, clean, lambda u: u > 0.0)
    print(f'stuck sensor: tracking {REFERENCE * 1e3:g} mm at '
          f'{np.mean(positions[start - 500:start]) * 1e3:.3f} mm, '
          f'input {np.min(efforts[start - 500:start]):.2f}..'
          f'{np.max(efforts[start - 500:start]):.2f} V; the guard declares the fault at the '
          f'sample {ms(stamps[declared] - before_ns):.0f} ms after the last one before, 0 V on '
          f'the wire {ms(stamps[zero] - stamps[declared]):.0f} ms after; {fault.message!r}; '
          f'commands again {ms(stamps[on] - clean_ns):.0f} ms after it ended; OK again; the '
          f'plant published {published:.0%} of the samples meanwhile')
    assert fault.message.endswith(reason) and 'stuck' in reason  # the controller's decision
    assert guard.stuck_faults == 1 and declared < clean
    # 2000 identical samples (stuck_time / dt), counted in those the plant published (most,
    # not all of them, in realtime): more than 2 s; then the realtime loop's latency. The
    # replay counts the samples this probe received and the controller those it received;
    # each misses a few the other has, so over 2000 samples the two 2000ths lie apart by a
    # part of a second: 400 ms allowed. From there to the end of the fault, every
    # sample on the wire is at 0 V (``zero``, above).
    assert stamps[zero] - before_ns <= 4.5e9 and stamps[zero] - stamps[declared] <= 400 * MS
    assert stamps[clean - 1] - stamps[zero] >= 250 * MS  # through the 0.3 s waited, at least
    # Stuck from the emulator's fault on, to its end. The samples still on their way when the
    # test marked the start carry live readings, and so do those the emulator sends before its
    # thread takes the request; how many varies with the machine's load: 5 on an idle machine,
    # 48 up to 255 samples after the mark in a full run. They are judged by their stamps (the
    # board's time, whatever their delivery): 0.5 s allowed, a quarter of stuck_time (2 s).
    live = np.flatnonzero(positions[start:clean] != positions[clean - 1])
    assert live.size == 0 or stamps[start + live[-1]] - before_ns <= 500 * MS, (
        live[-5:], ms(stamps[start + live[-1]] - before_ns))
    values = values_of(back)
    assert int(values['stuck sensor faults']) == 1 and int(values['sensor faults']) == 1
