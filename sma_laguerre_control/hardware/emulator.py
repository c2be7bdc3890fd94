"""
The device emulator: a simulated rig behind a pseudo-terminal, speaking docs/protocol.md.

``Device`` is firmware/device.c in Python, rule for rule (timing of commands, hold and timeout,
maximum duty, high-power time limit, over-current cut, RESET and REFUSED), so that the host
sees through the pty what it would see from a board. ``Emulator`` puts a ``Device`` and a rig
(``scenario.load_rig(name).build()``) behind a pty: each tick it integrates the rig over the
period that closes with the duty the device drove (the PWM's 8 bits: round(duty x 255 /
65535) / 255 of the supply voltage), reads the wire voltage and current of that period, closes
it (``Device.tick``), reads the position through the rig's seeded sensor and sends SAMPLE.
The emulator's ``calibration`` (a ``link.Calibration``) is the scaling of its readings, so a
host that uses it gets metres, volts and amperes back.

Time, in one of two modes:

realtime
    a tick every 1 / rate seconds of wall time, as a board does: a host that answers late
    sees HELD, one that stops sees TIMEOUT; ticks the emulator itself misses (a loaded
    machine) are samples lost, the sequence skips them as the firmware's does.
lockstep
    a test mode that no board has: the next tick only once the answer to the last sample
    (a COMMAND of its sequence) or a HELLO has come, so that a run is the same, bit for bit,
    whatever the timing of the machine. ``free_run(n)`` gives n ticks without waiting: a
    stalled host as the device sees it. A host needs no knowledge of the mode.

Faults, from any thread (they run on the emulator's own): ``pull_cable()`` (the pty closes and
the symlink goes), ``reset()`` (the device restarts: IDENTIFY, the sequence from 0, RESET
until greeted), ``corrupt(rate)`` (each byte sent replaced at that rate), ``inject(data)``
(raw bytes on the line), ``sensor_fault('stuck' | 'low' | 'high' | None)``, and ``at(n,
action)`` to run one of them when the n-th sample is sent. ``protocol_version`` makes a device
of another version (what a host must refuse). A stalled host is the host's: the emulator just
sees no commands.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
import os
from pathlib import Path
import queue
import random
import select
import threading
import time
import tty

from .link import Calibration, SUPPLY_VOLTAGE
from .protocol import (
    Command, DUTY_FULL, encode, FrameReader, Hello, Identify, MAX_CHANNELS, Measures,
    NOT_MEASURED, PROTOCOL_VERSION, Sample, Status)
from ..plant.rigs import AntagonisticPair, SingleWire
from ..plant.sensor import Sensor
from ..scenario.rigs import load_rig

MODES = ('realtime', 'lockstep')
SENSOR_FAULTS = ('stuck', 'low', 'high')


@dataclass(frozen=True)
class DeviceConfig:
    """The build options of a board (firmware/config.h), as IDENTIFY reports them."""

    channels: int = 1
    sample_rate_hz: int = 1000
    firmware: tuple[int, int, int] = (0, 1, 0)
    measures: Measures = Measures(7)
    adc_bits: int = 10
    pwm_bits: int = 8
    max_duty: int = 49152
    timeout_periods: int = 20
    high_power_duty: int = 45056
    high_power_periods: int = 8000
    overcurrent_counts: int = 900
    position_min: int = 2
    position_max: int = 1021
    version: int = PROTOCOL_VERSION
    """The protocol version the device speaks (another one only to test a host)."""

    def identify(self) -> Identify:
        """Return the IDENTIFY of this device."""
        return Identify(self.version, self.firmware, self.sample_rate_hz, self.channels,
                        self.measures, self.adc_bits, self.pwm_bits, self.max_duty,
                        self.timeout_periods, self.high_power_duty, self.high_power_periods,
                        self.overcurrent_counts)


class Device:
    """firmware/device.c: the device's side of the protocol and its safety, without hardware."""

    def __init__(self, config: DeviceConfig) -> None:
        self.config = config
        self.init()

    def init(self) -> None:
        """Start as after a reset: duty 0, not greeted (sma_device_init)."""
        n = MAX_CHANNELS
        self.sequence = 0
        self.sent = False
        self.greeted = False
        self.have_command = False
        self.fresh = False
        self.command_sequence = 0
        self.command_duty = [0] * n
        self.missed = 0
        self.refused = 0
        self.high_power = [0] * n
        self.high_power_cut = [False] * n
        self.over_current_cut = [False] * n
        self.duty = [0] * n
        self.voltage = [NOT_MEASURED] * n
        self.current = [NOT_MEASURED] * n
        self.flags = Status.TIMEOUT
        self.closed_duty = [0] * n
        self.closed_voltage = [NOT_MEASURED] * n
        self.closed_current = [NOT_MEASURED] * n
        self.closed_flags = Status.TIMEOUT

    def _accepted(self, command: Command) -> bool:
        last_sent = (self.sequence - 1) & 0xFFFF
        age = (last_sent - command.sequence) & 0xFFFF
        if not self.greeted or not self.sent or len(command.duty) != self.config.channels:
            return False
        if age > self.config.timeout_periods:
            return False
        if self.have_command:
            ahead = (command.sequence - self.command_sequence) & 0xFFFF
            if ahead == 0 or ahead >= 0x8000:
                return False
        return True

    def receive(self, message: object) -> Identify | None:
        """Take one decoded message (or None: a refused frame); return IDENTIFY to send."""
        if message is None:
            self.refused += 1
            return None
        if isinstance(message, Hello):
            # Every HELLO is answered; only one of this version greets; either way duty 0.
            self.greeted = message.version == self.config.version
            if not self.greeted:
                self.refused += 1
            self.have_command = False
            self.fresh = False
            return self.config.identify()
        if isinstance(message, Command) and self._accepted(message):
            self.have_command = True
            self.fresh = True
            self.command_sequence = message.sequence
            for c in range(MAX_CHANNELS):
                self.command_duty[c] = message.duty[c] if c < len(message.duty) else 0
            return None
        self.refused += 1
        return None

    def tick(self) -> None:
        """Close the period under way and decide the duty of the next (sma_device_tick)."""
        config = self.config
        flags = Status(0)
        self.closed_duty = list(self.duty)
        self.closed_voltage = list(self.voltage)
        self.closed_current = list(self.current)
        self.voltage = [NOT_MEASURED] * MAX_CHANNELS
        self.current = [NOT_MEASURED] * MAX_CHANNELS
        self.closed_flags = self.flags
        if self.fresh:
            self.missed = 0
        elif self.missed < 0xFFFF:
            self.missed += 1
        self.fresh = False
        if not self.have_command or self.missed > config.timeout_periods:
            flags |= Status.TIMEOUT
        elif not self.sent or self.command_sequence != (self.sequence - 1) & 0xFFFF:
            flags |= Status.HELD
        for c in range(MAX_CHANNELS):
            requested = 0
            if c < config.channels and Status.TIMEOUT not in flags:
                requested = self.command_duty[c]
            duty = requested
            if duty > config.max_duty:
                duty = config.max_duty
                flags |= Status.DUTY_LIMITED
            if duty > config.high_power_duty:
                if self.high_power_cut[c]:
                    pass
                elif self.high_power[c] < config.high_power_periods:
                    self.high_power[c] += 1
                else:
                    self.high_power_cut[c] = True
            else:
                self.high_power_cut[c] = False
                if self.high_power[c] > 0:
                    self.high_power[c] -= 1
            if self.high_power_cut[c]:
                duty = 0
                flags |= Status.HIGH_POWER
            if self.over_current_cut[c]:
                if Status.TIMEOUT not in flags and requested == 0:
                    self.over_current_cut[c] = False
                else:
                    duty = 0
                    flags |= Status.OVER_CURRENT
            self.duty[c] = duty
        self.flags = flags

    def sample(self, position: int) -> Sample:
        """Return SAMPLE of this tick: ``position`` and the closed period (sma_device_sample)."""
        config = self.config
        status = self.closed_flags
        if position != NOT_MEASURED and not config.position_min <= position <= (
                config.position_max):
            status |= Status.SENSOR_RANGE
        if not self.greeted:
            status |= Status.RESET
        if self.refused:
            status |= Status.REFUSED
            self.refused = 0
        n = config.channels
        sample = Sample(self.sequence, status, position, tuple(self.closed_duty[:n]),
                        tuple(self.closed_voltage[:n]), tuple(self.closed_current[:n]))
        self.sequence = (self.sequence + 1) & 0xFFFF
        self.sent = True
        return sample

    def measured(self, voltage: Sequence[int], current: Sequence[int]) -> int:
        """Take the period's readings; return a bit per channel cut now (sma_device_measured)."""
        config = self.config
        cut = 0
        for c in range(config.channels):
            self.voltage[c] = voltage[c]
            self.current[c] = current[c]
            if (current[c] != NOT_MEASURED and config.overcurrent_counts != NOT_MEASURED
                    and current[c] > config.overcurrent_counts):
                if self.duty[c] != 0:
                    cut |= 1 << c
                self.over_current_cut[c] = True
                self.duty[c] = 0
                self.flags |= Status.OVER_CURRENT
        return cut


def pwm_fraction(duty: int, pwm_bits: int = 8) -> float:
    """Return the fraction of the period a duty (0..65535) drives with a pwm_bits timer."""
    top = (1 << pwm_bits) - 1
    return round(duty * top / DUTY_FULL) / top


def counts(value: float, per_count: float, bits: int, offset: float = 0.0) -> int:
    """Return the ADC counts of a value: round((value - offset) / per_count), at the rails."""
    return max(0, min((1 << bits) - 1, round((value - offset) / per_count)))


CATCH_UP_LIMIT = 100
"""Realtime with ``catch_up``: the most missed periods sent late at once (0.1 s at 1 kHz)."""


@dataclass
class _Faults:
    corrupt_rate: float = 0.0
    sensor: str | None = None
    stuck_at: int | None = None
    schedule: list[tuple[int, Callable[[], None]]] = field(default_factory=list)


class Emulator:
    """
    A rig behind a pty, speaking the protocol as a board does (see the module's docstring).

    Parameters
    ----------
    rig:
        A rig name of sim/rigs or a rig file (``scenario.load_rig``).
    mode:
        'realtime' or 'lockstep'.
    link:
        A path for a symlink to the pty (replaced if it is one already), or None.
    seed:
        Seeds the sensor's noise and the byte corruption.
    config:
        The device's build options (its channels are the rig's).
    supply_voltage:
        The voltage at duty 100 % (default ``SUPPLY_VOLTAGE``, 4 V: max_duty drives 3 V).
    calibration:
        The scaling of the readings (default: 10 um per count from -1 mm, 5 V and 1 A full
        scale of the ADC).
    catch_up:
        Realtime: when the emulator's thread comes late (the host busy), send a sample for
        each period it missed, in order, as a board (with a processor of its own) would have
        sent them on time; up to ``CATCH_UP_LIMIT`` periods, the rest skipped. The periods sent
        late do not count towards the board's command timeout. Default: skip
        them all, so that the host sees them lost on the line, as from a board that missed
        its ticks. *Decision*: the fault tests catch up. Sharing a slow host with the plant,
        the identifier and the controller, this thread can miss ticks in bursts, and the
        plant then rightly cuts the wire for a line fault the test did not inject.

    """

    def __init__(self, rig: str = 'single_wire', mode: str = 'realtime', *,
                 link: str | os.PathLike[str] | None = None, seed: int = 0,
                 config: DeviceConfig | None = None, supply_voltage: float | None = None,
                 calibration: Calibration | None = None, catch_up: bool = False) -> None:
        if mode not in MODES:
            raise ValueError(f'mode must be one of {", ".join(MODES)}, got {mode!r}')
        self.mode = mode
        self.catch_up = catch_up
        self.rig_description = load_rig(rig)
        self.rig: SingleWire | AntagonisticPair = self.rig_description.build(seed)
        self.sensor: Sensor = self.rig_description.make_sensor(seed)
        config = config or DeviceConfig()
        self.config = replace(config, channels=self.rig.channels)
        self.device = Device(self.config)
        supply = supply_voltage or SUPPLY_VOLTAGE
        full = (1 << self.config.adc_bits) - 1
        self.calibration = calibration or Calibration(
            m_per_count=10e-6, offset_m=-1e-3, volts_per_count=5.0 / full,
            amps_per_count=1.0 / full, supply_voltage=supply)
        self.period = 1.0 / self.config.sample_rate_hz
        self.ticks = 0
        """Ticks so far (samples sent, over resets)."""
        self.skipped = 0
        """Realtime: periods that came and went without a sample (the thread late)."""
        self.caught_up = 0
        """Realtime with ``catch_up``: samples sent late for the periods the thread missed."""
        self.bytes_dropped = 0
        """Bytes the host did not take in time (the pty buffer full)."""
        self.received: list[object] = []
        """Messages decoded from the host, in order (for tests)."""
        self._rng = random.Random(seed)
        self._faults = _Faults()
        self._requests: queue.SimpleQueue[Callable[[], None]] = queue.SimpleQueue()
        self._credits = 0
        self._answered = False
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._reader = FrameReader()
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no echo, no line editing: a byte is a byte
        os.set_blocking(self._master, False)
        self._wake_r, self._wake_w = os.pipe()
        self.path = os.ttyname(self._slave)
        """The pty the host opens."""
        self.link = Path(link) if link is not None else None
        if self.link is not None:
            if self.link.is_symlink():
                self.link.unlink()
            self.link.symlink_to(self.path)
        self.closed = False

    # --- Running ------------------------------------------------------------------------------

    def start(self) -> Emulator:
        """Run in a background thread (the test's way); return self."""
        self._thread = threading.Thread(target=self.run, name='sma-emulator', daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop running and close the pty."""
        self._stop.set()
        self._wake()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=10.0)
        self._close()

    def __enter__(self) -> Emulator:
        """Start in a background thread."""
        return self.start()

    def __exit__(self, *exc: object) -> None:
        """Stop."""
        self.stop()

    def run(self) -> None:
        """Run until ``stop()`` or a pulled cable: the board's main loop."""
        self._announce()
        self._tick(first=True)
        next_tick = time.monotonic() + self.period
        while not self._stop.is_set() and not self.closed:
            if self.mode == 'realtime':
                timeout: float | None = max(0.0, next_tick - time.monotonic())
            else:
                timeout = 0.0 if (self._answered or self._credits) else None
            try:
                ready, _, _ = select.select([self._master, self._wake_r], [], [], timeout)
            except (OSError, ValueError):
                break
            if self._wake_r in ready:
                os.read(self._wake_r, 4096)
            self._serve_requests()
            if self.closed or self._stop.is_set():
                break
            if self._master in ready:
                self._receive()
            if self.closed:
                break
            if self.mode == 'realtime':
                now = time.monotonic()
                if now >= next_tick:
                    missed = int((now - next_tick) / self.period)
                    next_tick += (missed + 1) * self.period
                    sent = min(missed, CATCH_UP_LIMIT) if self.catch_up else 0
                    for _ in range(sent):  # each on its own period, in order
                        self._late_tick()
                    skipped = missed - sent
                    self.skipped += skipped
                    self.device.sequence = (self.device.sequence + skipped) & 0xFFFF
                    self._tick(periods=skipped + 1)
            elif self._answered or self._credits:
                if not self._answered:
                    self._credits -= 1
                self._tick()

    # --- Faults and the test API (thread-safe) ------------------------------------------------

    def free_run(self, ticks: int) -> None:
        """Lockstep: tick ``ticks`` times without waiting for answers (a stalled host)."""
        def grant() -> None:
            self._credits += ticks
        self._request(grant)

    def pull_cable(self) -> None:
        """Close the pty (and remove the symlink): the host's port fails."""
        self._request(self._close)

    def reset(self) -> None:
        """Reset the device: 0x00 and IDENTIFY, samples from sequence 0 with RESET."""
        self._request(self._reset)

    def corrupt(self, rate: float) -> None:
        """Replace each byte sent by a random other one with probability ``rate``."""
        if not 0.0 <= rate <= 1.0:
            raise ValueError(f'corrupt rate must be in [0, 1], got {rate!r}')

        def set_rate() -> None:
            self._faults.corrupt_rate = rate
        self._request(set_rate)

    def inject(self, data: bytes) -> None:
        """Send raw bytes on the line (garbage, a partial frame)."""
        self._request(lambda: self._send(bytes(data), corrupt=False))

    def sensor_fault(self, fault: str | None) -> None:
        """Make the position reading 'stuck' (at its last value), 'low', 'high', or None."""
        if fault is not None and fault not in SENSOR_FAULTS:
            raise ValueError(f'sensor fault must be one of {", ".join(SENSOR_FAULTS)} or None, '
                             f'got {fault!r}')

        def set_fault() -> None:
            self._faults.sensor = fault
            self._faults.stuck_at = None
        self._request(set_fault)

    def at(self, sample: int, action: Callable[[], None]) -> None:
        """Run ``action`` (e.g. ``emulator.reset``) once ``sample`` samples have been sent."""
        def schedule() -> None:
            self._faults.schedule.append((sample, action))
        self._request(schedule)

    # --- Inside -------------------------------------------------------------------------------

    def _request(self, action: Callable[[], None]) -> None:
        self._requests.put(action)
        self._wake()

    def _wake(self) -> None:
        try:
            os.write(self._wake_w, b'\x00')
        except OSError:
            pass

    def _serve_requests(self) -> None:
        while True:
            try:
                action = self._requests.get_nowait()
            except queue.Empty:
                return
            action()

    def _announce(self) -> None:
        self._send(b'\x00' + encode(self.config.identify()))

    def _reset(self) -> None:
        self.device.init()
        self._reader = FrameReader()
        self._answered = False
        self._announce()
        if self.mode == 'lockstep':
            self._tick()  # a board starts ticking at once, whoever listens

    def _receive(self) -> None:
        try:
            data = os.read(self._master, 4096)
        except BlockingIOError:
            return
        except OSError:
            return  # no host has the pty open (EIO): nothing came
        reader = self._reader
        errors = reader.errors
        messages = reader.feed(data)
        for _ in range(reader.errors - errors):
            self.device.receive(None)
        for message in messages:
            self.received.append(message)
            reply = self.device.receive(message)
            if reply is not None:
                self._send(encode(reply))
            if isinstance(message, Hello) or (
                    isinstance(message, Command)
                    and message.sequence == (self.device.sequence - 1) & 0xFFFF):
                self._answered = True

    def _late_tick(self) -> None:
        """Send a missed period's sample late (``catch_up``); no count towards the timeout."""
        missed_commands = self.device.missed  # the host could not answer a sample not sent
        self._tick()
        self.device.missed = missed_commands
        self.caught_up += 1

    def _tick(self, periods: int = 1, first: bool = False) -> None:
        device, config, rig = self.device, self.config, self.rig
        cal = self.calibration
        if not first:
            fractions = [pwm_fraction(device.duty[c], config.pwm_bits)
                         for c in range(config.channels)]
            volts = [min(rig.supply_limit, f * cal.supply_voltage) for f in fractions]
            rig.apply(volts, periods * self.period)
            wires = [rig.wire] if isinstance(rig, SingleWire) else [rig.left, rig.right]
            voltage = [NOT_MEASURED] * MAX_CHANNELS
            current = [NOT_MEASURED] * MAX_CHANNELS
            for c in range(config.channels):
                if Measures.VOLTAGE in config.measures:
                    voltage[c] = counts(volts[c], cal.volts_per_count, config.adc_bits)
                if Measures.CURRENT in config.measures:
                    current[c] = counts(wires[c].current, cal.amps_per_count, config.adc_bits)
            device.measured(voltage, current)
        device.tick()
        position = NOT_MEASURED
        measured = self.sensor.measure(rig.displacement)
        if Measures.POSITION in config.measures:
            position = counts(measured, cal.m_per_count, config.adc_bits, cal.offset_m)
            faults = self._faults
            if faults.sensor == 'stuck':
                if faults.stuck_at is None:
                    faults.stuck_at = position
                position = faults.stuck_at
            elif faults.sensor == 'low':
                position = 0
            elif faults.sensor == 'high':
                position = (1 << config.adc_bits) - 1
        self._answered = False
        self._send(encode(device.sample(position)))
        self.ticks += 1
        due = [(n, a) for n, a in self._faults.schedule if n <= self.ticks]
        if due:
            self._faults.schedule = [(n, a) for n, a in self._faults.schedule
                                     if n > self.ticks]
            for _, action in due:
                action()

    def _send(self, data: bytes, corrupt: bool = True) -> None:
        if self.closed:
            return
        rate = self._faults.corrupt_rate
        if corrupt and rate > 0.0:
            out = bytearray(data)
            for index in range(len(out)):
                if self._rng.random() < rate:
                    out[index] = (out[index] + self._rng.randrange(1, 256)) & 0xFF
            data = bytes(out)
        try:
            written = os.write(self._master, data)
        except BlockingIOError:
            written = 0
        except OSError:
            return
        self.bytes_dropped += len(data) - written

    def _close(self) -> None:
        if self.closed:
            return
        self.closed = True
        for fd in (self._master, self._slave, self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass
        if self.link is not None and self.link.is_symlink():
            try:
                self.link.unlink()
            except OSError:
                pass
