"""
The plant node's serial backend without ROS: one board, every answer through the safety layer.

Two objects, one per thread of the node:

``LinkReader`` (its own thread) waits on the port and hands each decoded sample over (a
deque and a wake-up callback: the node's guard condition). When the device is lost it says
why and opens the port again every ``reconnect_interval`` seconds, for ever.

``SerialPlant`` (the node's thread) takes each sample in order (``take``) and answers the
newest one (``answer``). For each sample, in order:

1. **Time.** In ``realtime`` the stamp is the link's (``protocol.SampleClock``: t0 + k / rate
   on the host's clock, t0 anchored on the first sample after each (re)connection). In
   ``lockstep`` (the emulator's test mode, which waits for each answer) the stamp is the
   node's sample count times the period, as the simulation backend's, so that a run does not
   depend on the machine's timing. Either way a lost sample leaves a gap of whole periods,
   and the count goes on across device resets and reconnections (it never goes back).
2. **What was applied.** ``effort`` is the duty the device drove over the period before, at
   its PWM's resolution (IDENTIFY's ``pwm_bits``), times the supply voltage: the input the
   wire really had, after the device's own limits and timeout. *Decision*: not the measured
   voltage (noisy, and never exactly 0 on a board), which goes, with the current, into the
   safety estimate instead (``SafetyLayer.advance`` over the periods since the last sample).
3. **Faults the host judges** (each cuts every wire to 0 V, says why, and ends by itself):
   a position reading outside the sensor's range (the device's SENSOR_RANGE: the rails of the
   ADC, an unplugged or saturated sensor) is published as NaN and cuts the voltage from that
   sample on, until ``recovery_samples`` readings in range in a row; a line that loses more
   than ``max_lost_share`` of the samples of a block of ``block_samples`` periods (corrupted
   bytes, a bad cable, a host that stalled) cuts it until a block loses less than half of
   that. The faults the device judges (command timeout, duty limit, high power, over-current)
   are counted from its status flags.

``answer(commands)`` sends the newest sample its COMMAND: the safety layer's voltages
(``SafetyLayer.limit``), or 0 V while a host fault holds, as duties. A lost device needs no
answer: the board's command timeout drives 0 V after ``command_timeout_periods``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import replace
import math
import threading

from .link import DeviceLink, LinkError, Reading
from .protocol import DUTY_FULL, Identify, Measures, Status
from ..safety.layer import SafetyLayer

COUNTED = (Status.HELD | Status.TIMEOUT | Status.DUTY_LIMITED | Status.HIGH_POWER
           | Status.OVER_CURRENT | Status.REFUSED)
"""The device's flags that ``SerialPlant`` counts (diagnostics)."""


def pwm_volts(duty: int, pwm_bits: int, supply_voltage: float) -> float:
    """Return the mean voltage a duty (0..65535) drives through a pwm_bits timer, V."""
    top = (1 << pwm_bits) - 1
    return round(duty * top / DUTY_FULL) / top * supply_voltage


def check_device(identify: Identify, channels: int, sample_rate: float) -> None:
    """Raise LinkError unless the device drives ``channels`` wires at ``sample_rate`` Hz."""
    if identify.channels != channels:
        raise LinkError(f'the device drives {identify.channels} wire(s); the rig needs '
                        f'{channels}')
    if identify.sample_rate_hz != sample_rate:
        raise LinkError(f'the device samples at {identify.sample_rate_hz} Hz; sample_rate is '
                        f"{sample_rate:g} Hz (set sample_rate to the device's for every node)")
    if Measures.POSITION not in identify.measures:
        raise LinkError('the device does not measure the position (IDENTIFY measures '
                        f'{identify.measures!r})')


class LinkReader:
    """
    The link's own thread: read samples, hand them over, reconnect when the device is lost.

    ``lock`` guards the link: ``SerialPlant.answer`` writes under it. ``wake`` is called
    (from this thread) after samples or an event were queued.
    """

    def __init__(self, link: DeviceLink, channels: int, sample_rate: float,
                 wake: Callable[[], None], reconnect_interval: float = 0.5) -> None:
        self.link = link
        self.channels = channels
        self.sample_rate = sample_rate
        self.lock = threading.Lock()
        self.readings: deque[Reading] = deque()
        self.events: deque[tuple[bool, str]] = deque()
        """(is an error, text): what the node logs (loss, reconnection, reset, refusal)."""
        self.connected = link.is_open
        self.lost_reason = ''
        """Why the device is not connected ('' while it is)."""
        self.reconnect_interval = reconnect_interval
        self._reconnected = False  # the next reading is the first of a new session
        self._loss = ''  # why the device was lost
        self._attempt = ''  # why the last attempt to open it again failed
        self._wake = wake
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def restart(self) -> None:
        """
        Greet the device again, then start the thread (realtime: the node's start).

        The samples the board sent while the node was starting (since ``open``) wait in the
        port's buffer: stamped from the first of them, every stamp would be late by that wait.
        Opening again flushes them, and the clock anchors on a sample that has just come.
        """
        try:
            self._open()
        except LinkError as error:
            self.connected = False
            self.lost_reason = self._loss = str(error)
            self._say(True, f'{error}; reconnecting every {self.reconnect_interval:g} s')
        self.start()

    def start(self) -> None:
        """Start the thread."""
        self._thread = threading.Thread(target=self._run, name='sma-link', daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the thread and close the port."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        with self.lock:
            self.link.close()

    def _say(self, error: bool, text: str) -> None:
        self.events.append((error, text))
        self._wake()

    def _run(self) -> None:
        link = self.link
        while not self._stop.is_set():
            if not self.connected:
                self._reconnect()
                continue
            try:
                link.wait(0.05)
                with self.lock:
                    readings = link.poll(0.0)
                    events = link.drain_events()
            except LinkError as error:  # LinkLost, or another protocol version
                # (an answer that found the port failed closed it: its reason is the loss's)
                reason = (link.last_loss if str(error).startswith('poll: the link is not open')
                          else str(error))
                self.connected = False
                self.lost_reason = self._loss = reason
                self._say(True, f"{reason}; 0 V (the device's own command timeout); "
                                f'reconnecting every {self.reconnect_interval:g} s')
                continue
            for text in events:
                self._say(False, text)
            if readings:
                if self._reconnected:  # the link's count restarts: SerialPlant anchors again
                    self._reconnected = False
                    readings[0] = replace(readings[0], reset=True)
                self.readings.extend(readings)
                self._wake()

    def _open(self, again: bool = False) -> Identify:
        """Open the link's port (counted as a reconnection if ``again``); check the device."""
        with self.lock:
            link = self.link
            identify = link.reconnect() if again else link.open(str(link.port), link.baud)
            check_device(identify, self.channels, self.sample_rate)
        return identify

    def _reconnect(self) -> None:
        if self._stop.wait(self.reconnect_interval):
            return
        try:
            identify = self._open(again=True)
        except LinkError as error:
            with self.lock:
                self.link.close()
            text = str(error)
            if text != self._attempt:  # say each new reason once, not every interval
                self._attempt = text
                self.lost_reason = f'{self._loss} (reconnecting: {text})'
                self._say(True, f'reconnecting: {text}')
            return
        self._reconnected = True
        self.connected = True
        self.lost_reason = self._loss = self._attempt = ''
        self._say(False, f'device back on {self.link.port}: firmware '
                         f'{".".join(map(str, identify.firmware))}, {identify.sample_rate_hz} Hz')


class SerialPlant:
    """
    The node-side half of the serial backend: see the module's docstring.

    Parameters
    ----------
    link:
        An open ``DeviceLink`` (its IDENTIFY checked with ``check_device``).
    safety:
        The safety layer of the rig's wires.
    dt:
        The sample period, s (the device's).
    lockstep:
        Stamp from the sample count (the emulator's lockstep mode), not the link's clock.
    recovery_samples, block_samples, max_lost_share:
        The host faults' settings (the module's docstring).

    """

    def __init__(self, link: DeviceLink, safety: SafetyLayer, dt: float, lockstep: bool, *,
                 recovery_samples: int = 20, block_samples: int = 100,
                 max_lost_share: float = 0.2) -> None:
        self.link = link
        self.safety = safety
        self.dt = dt
        self.dt_ns = int(round(dt * 1e9))
        self.lockstep = lockstep
        self.channels = safety.channels
        self.recovery_samples = recovery_samples
        self.block_samples = block_samples
        self.max_lost_share = max_lost_share
        # The newest sample taken
        self.k = -1
        """The node's count of the newest sample taken (gaps kept, never back)."""
        self.stamp_ns = 0
        self.position = math.nan
        self.sequence = -1
        """The device's sequence of the newest sample (-1: none; not answerable)."""
        self.applied = [0.0] * self.channels
        """The voltage the device drove over the period before the newest sample, V."""
        self.voltage = [math.nan] * self.channels
        self.current = [math.nan] * self.channels
        self._offset: int | None = None  # node k = link k + offset
        self._shift_ns = 0  # realtime: added to the link's stamps, so that none goes back
        # Host faults
        self.sensor_fault = False
        self._in_range = 0
        self.line_fault = False
        self.line_reason = ''
        self._block_start = 0
        self._block_received = 0
        self.last_block_lost = 0.0
        # Counts
        self.samples = 0
        self.answers = 0
        self.unanswered = 0
        """Answers the link could not send (a sample from before the device took the HELLO)."""
        self.sensor_range_samples = 0
        self.sensor_faults = 0
        self.line_faults = 0
        self.flag_counts = dict.fromkeys(
            (flag for flag in Status if flag & COUNTED), 0)
        self.last_flag_k = dict.fromkeys(self.flag_counts, -(10**12))
        self.events: deque[tuple[bool, str]] = deque()
        """(is an error, text): the host faults' starts and ends, for the node to log."""
        self._zero = [0.0] * self.channels

    @property
    def fault(self) -> str:
        """Return why the host holds every wire at 0 V ('' if it does not)."""
        reasons = []
        if self.sensor_fault:
            reasons.append('position sensor out of range (SENSOR_RANGE)')
        if self.line_fault:
            reasons.append(self.line_reason)
        return '; '.join(reasons)

    def take(self, reading: Reading) -> bool:
        """
        Take the next sample (in the order they came): time, what was applied, faults.

        Return whether it was taken (False: a duplicate or a sample behind a newer one).
        """
        if reading.reset or self._offset is None:
            self._offset = self.k + 1 - reading.k
            # The link's clock is anchored again on this sample: its stamps must not go back
            # behind those before (the old anchor may have been later, on a delayed sample).
            self._shift_ns = (max(0, self.stamp_ns + self.dt_ns - reading.stamp_ns)
                              if self.k >= 0 else 0)
        k = reading.k + self._offset
        periods = k - self.k if self.k >= 0 else 1
        if periods < 1:
            return False  # a duplicate or a late sample: the newer one was taken
        self.k = k
        self.samples += 1
        self.sequence = reading.sequence
        self.stamp_ns = (k * self.dt_ns if self.lockstep else reading.stamp_ns + self._shift_ns)
        identify = self.link.identify
        bits = identify.pwm_bits if identify is not None else 16
        supply = self.link.calibration.supply_voltage
        status = reading.status
        for c in range(self.channels):
            self.applied[c] = pwm_volts(reading.sample.duty[c], bits, supply)
            voltage = reading.voltage[c]
            self.voltage[c] = voltage if math.isfinite(voltage) else self.applied[c]
            self.current[c] = reading.current[c]
        self.safety.advance(periods * self.dt, self.voltage, self.current)
        if status & COUNTED:  # most samples carry none: no loop over the flags
            for flag in self.flag_counts:
                if flag in status:
                    self.flag_counts[flag] += 1
                    self.last_flag_k[flag] = k
        self._judge_sensor(Status.SENSOR_RANGE in status, reading.position)
        self._judge_line(k)
        return True

    def _judge_sensor(self, out_of_range: bool, position: float) -> None:
        if out_of_range or not math.isfinite(position):
            self.position = math.nan
            self.sensor_range_samples += 1
            self._in_range = 0
            if not self.sensor_fault:
                self.sensor_fault = True
                self.sensor_faults += 1
                self.events.append((True, 'position sensor out of range (the device reports '
                                          'SENSOR_RANGE: unplugged or saturated): 0 V on every '
                                          'wire, the position published as NaN'))
            return
        self.position = position
        if self.sensor_fault:
            self._in_range += 1
            if self._in_range >= self.recovery_samples:
                self.sensor_fault = False
                self.events.append((False, f'position sensor back in range for '
                                           f'{self.recovery_samples} samples: the commands '
                                           'reach the wires again'))

    def _judge_line(self, k: int) -> None:
        self._block_received += 1
        periods = k - self._block_start + 1
        if periods < self.block_samples:
            return
        lost = 1.0 - self._block_received / periods
        self.last_block_lost = lost
        self._block_start = k + 1
        self._block_received = 0
        if not self.line_fault and lost > self.max_lost_share:
            self.line_fault = True
            self.line_faults += 1
            self.line_reason = (f'the line lost {lost:.0%} of the last {periods} samples '
                                f'(more than {self.max_lost_share:.0%}: corrupted bytes, a bad '
                                'cable or a stalled host)')
            self.events.append((True, f'{self.line_reason}: 0 V on every wire'))
        elif self.line_fault and lost < self.max_lost_share / 2:
            self.line_fault = False
            self.events.append((False, f'the line lost {lost:.0%} of the last {periods} '
                                       'samples: the commands reach the wires again'))
            self.line_reason = ''

    def answer(self, commands: Sequence[float], lock: threading.Lock | None = None) -> bool:
        """Answer the newest sample with these voltages (through the safety layer and faults)."""
        if self.sequence < 0:
            return False
        volts = self.safety.limit(commands)
        if self.sensor_fault or self.line_fault:
            volts = self._zero
        try:
            if lock is None:
                sent = self.link.command_volts(self.sequence, volts)
            else:
                with lock:
                    sent = self.link.is_open and self.link.command_volts(self.sequence, volts)
        except LinkError:
            sent = False  # lost between the sample and its answer: the reader says so
        if sent:
            self.answers += 1
        else:
            self.unanswered += 1
        return sent

    def recent(self, flag: Status, samples: int) -> bool:
        """Return whether the device reported ``flag`` within the last ``samples`` samples."""
        return self.k - self.last_flag_k[flag] < samples
