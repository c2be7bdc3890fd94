"""
The host's side of the serial line (docs/protocol.md): greet a board, read its samples, answer.

ROS-free, synchronous, no threads: ``DeviceLink`` owns one pyserial port and does its work in
the calls a node makes from its own loop or timer. ``open(port, baud)`` sends a lone 0x00 and
HELLO and waits for IDENTIFY (refusing a wrong protocol version, or a line that carries no
IDENTIFY, with a ``LinkError`` that says what came); ``poll(timeout)`` returns the SAMPLEs
decoded since the last call, as ``Reading``s (stamped from the device's sequence, converted
by the ``Calibration``); ``command(sequence, duties)`` answers one. ``stats`` counts what the
line and the device report: garbage and refused frames, lost and late samples, HELD, TIMEOUT,
REFUSED, device resets.

A **device reset** (RESET in a sample after the device has been greeted, or the sequence
restarting) is handled in ``poll``: the link greets again, anchors its clock again, marks the
reading ``reset`` and records an event (``drain_events``). A **pulled cable** (a serial error,
the end of the port, or no sample for ``silence_timeout`` seconds since the last sample or
command) closes the port and raises ``LinkLost``; ``reconnect()`` opens the same port again.

A sample that carries RESET was sent before the device took the host's HELLO: it is not
answered (``command`` returns False), since the HELLO drops any command anyway; on opening,
such samples are dropped, so that the clock anchors on the first sample of the session. The
link does not know, and need not know, whether a board or the emulator (realtime or lockstep)
is at the other end.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
import math
import select
import time
from typing import Any

import serial  # type: ignore[import-untyped]

from .protocol import (
    Command, DUTY_FULL, encode, FrameReader, Hello, Identify, Message, NOT_MEASURED,
    ProtocolError, Reason, Sample, SampleClock, sequence_delta, SEQUENCE_MODULUS, Status)

BAUD = 1_000_000
"""The line's rate (docs/protocol.md, "Link")."""
SUPPLY_VOLTAGE = 4.0
"""The shipped board's wire supply, V: its maximum duty (75 %, firmware/config.h) drives 3.0 V,
the rigs' limit (docs/hardware.md, "Wiring")."""


class LinkError(RuntimeError):
    """The link cannot be used: the port, the handshake or the device's answer is wrong."""


class LinkLost(LinkError):
    """The device went away: the port failed or closed, or no sample came for too long."""


@dataclass(frozen=True)
class Calibration:
    """
    Raw ADC counts to SI units, and voltages to duties: the host's side of the board's scaling.

    position (m) = counts * m_per_count + offset_m; voltage (V) = counts * volts_per_count;
    current (A) = counts * amps_per_count; a duty of d / 65535 drives d / 65535 *
    supply_voltage. A reading the device does not take (NOT_MEASURED) is NaN.
    """

    m_per_count: float = 1.0
    offset_m: float = 0.0
    volts_per_count: float = 1.0
    amps_per_count: float = 1.0
    supply_voltage: float = 1.0
    """The voltage across the wire at duty 100 %, V."""

    def __post_init__(self) -> None:
        """Refuse values that are not finite, and scales or a supply that are not > 0."""
        for name in ('m_per_count', 'volts_per_count', 'amps_per_count', 'supply_voltage'):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0.0:
                raise ValueError(f'calibration {name} must be finite and > 0, got {value!r}')
        if not math.isfinite(self.offset_m):
            raise ValueError(f'calibration offset_m must be finite, got {self.offset_m!r}')

    def position(self, counts: int) -> float:
        """Return the position of a reading, m (NaN: not measured)."""
        if counts == NOT_MEASURED:
            return math.nan
        return counts * self.m_per_count + self.offset_m

    def voltage(self, counts: int) -> float:
        """Return the wire voltage of a reading, V (NaN: not measured)."""
        return math.nan if counts == NOT_MEASURED else counts * self.volts_per_count

    def current(self, counts: int) -> float:
        """Return the wire current of a reading, A (NaN: not measured)."""
        return math.nan if counts == NOT_MEASURED else counts * self.amps_per_count

    def duty(self, volts: float) -> int:
        """Return the PWM duty, 0..65535, that drives ``volts`` from the supply (NaN: 0)."""
        if not volts > 0.0:
            return 0
        return min(DUTY_FULL, round(volts / self.supply_voltage * DUTY_FULL))

    def volts(self, duty: int) -> float:
        """Return the voltage a duty (0..65535) drives, V."""
        return duty / DUTY_FULL * self.supply_voltage


@dataclass(frozen=True)
class Reading:
    """One SAMPLE as the host sees it: the raw message, its count, stamp and SI values."""

    sample: Sample
    k: int
    """The sample count (the sequence unwrapped; it restarts after a device reset)."""
    stamp_ns: int
    """t0 + k / rate on the host's clock (``protocol.SampleClock``)."""
    position: float
    """m, read at the tick that starts the sample's period (NaN: not measured)."""
    duty: tuple[float, ...]
    """The duty the device drove over the period before, 0..1 per channel (after its limits)."""
    voltage: tuple[float, ...]
    """V per channel over the period before (NaN: not measured)."""
    current: tuple[float, ...]
    """A per channel over the period before (NaN: not measured)."""
    reset: bool = False
    """The first sample of a device reset that this sample revealed."""

    @property
    def sequence(self) -> int:
        """Return the sample's u16 sequence, what ``DeviceLink.command`` answers."""
        return self.sample.sequence

    @property
    def status(self) -> Status:
        """Return the sample's status flags."""
        return self.sample.status


@dataclass
class LinkStats:
    """What the link counted since it was made (over every reconnection)."""

    samples: int = 0
    commands: int = 0
    lost: int = 0
    """Samples skipped by the sequence (lost on the line or by the device)."""
    late: int = 0
    """Samples that came behind a newer one (duplicates, reordering)."""
    held: int = 0
    timeouts: int = 0
    device_refused: int = 0
    """Samples with REFUSED: the device refused a frame of ours."""
    before_greeting: int = 0
    """Samples dropped on opening: sent (with RESET) before the device took the HELLO."""
    resets: int = 0
    """Device resets detected mid-run."""
    reconnects: int = 0
    losses: int = 0
    """Times the device was lost (LinkLost)."""
    skipped_bytes: int = 0
    """Bytes not part of a decoded frame (garbage, refused frames)."""
    write_timeouts: int = 0
    """Writes that timed out (not taken for a loss: a device gone stops sending too)."""
    refused: dict[Reason, int] = field(default_factory=lambda: dict.fromkeys(Reason, 0))
    """Frames refused by the host's reader, by reason (GARBAGE: runs of bytes)."""

    @property
    def crc_errors(self) -> int:
        """Return the frames refused for a bad CRC."""
        return self.refused[Reason.CRC]

    @property
    def frame_errors(self) -> int:
        """Return the frames refused for any reason but garbage before a first delimiter."""
        return sum(n for reason, n in self.refused.items() if reason is not Reason.GARBAGE)


def _describe(data: bytes, limit: int = 24) -> str:
    """Return the first bytes of ``data`` in hex (and how many there were)."""
    if not data:
        return 'nothing'
    shown = data[:limit].hex(' ')
    return f'{len(data)} bytes ({shown}{" ..." if len(data) > limit else ""})'


class DeviceLink:
    """
    The host's end of one serial line to a board (or the emulator): see the module's docstring.

    Parameters
    ----------
    calibration:
        Counts to metres, volts and amperes, and volts to duties.
    handshake_timeout:
        Seconds ``open`` waits for IDENTIFY.
    silence_timeout:
        Seconds without a sample (counted from the last sample or command, whichever is later)
        after which the device is taken as lost. A board streams at its rate whatever the host
        does; this only detects death.
    hello_retry:
        Samples still carrying RESET after a HELLO before the HELLO is sent again (a HELLO lost
        on the line).
    clock_ns:
        The host's clock for stamps and timeouts, integer ns (default ``time.monotonic_ns``).
    serial_factory:
        Makes the port (default ``serial.serial_for_url``; tests may pass their own).
    lockstep:
        The device speaks only after an answer (the emulator's lockstep test mode): silence
        then counts from the last command alone, so that a host that takes its time to answer
        is not taken for a lost device.

    """

    def __init__(self, calibration: Calibration | None = None, *,
                 handshake_timeout: float = 2.0, silence_timeout: float = 0.5,
                 hello_retry: int = 100, clock_ns: Callable[[], int] = time.monotonic_ns,
                 serial_factory: Callable[..., Any] | None = None,
                 lockstep: bool = False) -> None:
        if not handshake_timeout > 0.0 or not silence_timeout > 0.0:
            raise ValueError('handshake_timeout and silence_timeout must be > 0')
        self.calibration = calibration or Calibration()
        self.handshake_timeout = float(handshake_timeout)
        self.silence_timeout = float(silence_timeout)
        self.hello_retry = int(hello_retry)
        self._clock_ns = clock_ns
        self._factory = serial_factory or serial.serial_for_url
        self.lockstep = bool(lockstep)
        self.last_loss = ''
        """Why the device was last lost ('' if never)."""
        self.port: str | None = None
        self.baud = BAUD
        self.identify: Identify | None = None
        """The device's IDENTIFY (of the last handshake)."""
        self.stats = LinkStats()
        self.clock: SampleClock | None = None
        self._serial: Any = None
        self._reader = FrameReader()
        self._seen_refused = dict.fromkeys(Reason, 0)
        self._seen_skipped = 0
        self._pending: list[Message] = []
        self._events: list[str] = []
        self._greeted_seen = False  # a sample without RESET since the last HELLO
        self._opening = False       # no sample without RESET since open()
        self._reset_samples = 0     # samples with RESET since the last HELLO
        self._unanswerable: dict[int, None] = {}  # sequences of recent samples with RESET
        self._newest: int | None = None  # the newest sequence seen
        self._last_life_ns = 0

    # --- Opening and closing ------------------------------------------------------------------

    @property
    def is_open(self) -> bool:
        """Return whether the port is open (and the device was identified)."""
        return self._serial is not None and self.identify is not None

    def open(self, port: str, baud: int = BAUD) -> Identify:  # noqa: A003 (the port's verb)
        """
        Open ``port``, greet the device and return its IDENTIFY.

        Raises LinkError when the port cannot be opened, when the device speaks another
        protocol version (the message names both versions), or when no IDENTIFY comes within
        ``handshake_timeout`` (the message says what came instead).
        """
        self.close()
        self.port, self.baud = port, int(baud)
        try:
            self._serial = self._factory(port, baudrate=self.baud, timeout=0,
                                         write_timeout=self.silence_timeout)
        except (serial.SerialException, OSError, ValueError) as error:
            self._serial = None
            raise LinkError(f'cannot open {port}: {error}') from None
        # pyserial flushes the port's input on opening, so the answer to our HELLO is the first
        # whole frame: the reader starts synchronised (the tail of a frame cut by the flush is
        # then one refused frame, not taken for garbage with the IDENTIFY after it).
        self._reader = FrameReader(synchronised=True)
        self._seen_refused = dict.fromkeys(Reason, 0)
        self._seen_skipped = 0
        self._pending = []
        received = bytearray()
        try:
            # What the device sent before it took the HELLO carries RESET and is dropped (see
            # poll). If no IDENTIFY comes (a HELLO lost on the line), HELLO again.
            retry_ns = int(self.handshake_timeout / 4 * 1e9)
            deadline = self._clock_ns() + int(self.handshake_timeout * 1e9)
            next_hello = self._clock_ns()
            while True:
                now = self._clock_ns()
                remaining = (deadline - now) / 1e9
                if remaining <= 0.0:
                    raise LinkError(self._no_identify(port, bytes(received)))
                if now >= next_hello:
                    self._hello()
                    next_hello = now + retry_ns
                data = self._read(min(remaining, retry_ns / 1e9, 0.05))
                received += data
                messages = self._feed(data)
                if self._reader.last_error is not None and (
                        self._reader.last_error.reason is Reason.VERSION):
                    raise LinkError(f'{port}: {self._reader.last_error.detail}')
                for index, message in enumerate(messages):
                    if isinstance(message, Identify):
                        self._identified(message)
                        self._pending = [m for m in messages[index + 1:]
                                         if not isinstance(m, Identify)]
                        return message
        except LinkError:
            self.close()
            raise

    def reconnect(self) -> Identify:
        """Open the last port again (after ``LinkLost`` or a reset); return the IDENTIFY."""
        if self.port is None:
            raise LinkError('reconnect: the link was never opened')
        identify = self.open(self.port, self.baud)
        self.stats.reconnects += 1
        return identify

    def close(self) -> None:
        """Close the port (nothing if it is closed)."""
        port, self._serial = self._serial, None
        self.identify = None
        if port is not None:
            try:
                port.close()
            except (serial.SerialException, OSError):
                pass

    def __enter__(self) -> DeviceLink:
        """Return the link (open it with ``open``)."""
        return self

    def __exit__(self, *exc: object) -> None:
        """Close the port."""
        self.close()

    # --- The loop -----------------------------------------------------------------------------

    def poll(self, timeout: float = 0.0) -> list[Reading]:
        """
        Return the samples decoded since the last call, oldest first.

        Waits up to ``timeout`` seconds when nothing has come yet (0: never waits). Raises
        LinkLost when the device is gone (the port is then closed; ``reconnect`` opens it
        again), LinkError when the device starts to speak another protocol version.
        """
        if not self.is_open:
            raise LinkError('poll: the link is not open')
        messages, self._pending = self._pending, []
        if not messages:
            messages = self._feed(self._read(timeout))
        else:
            messages += self._feed(self._read(0.0))
        error = self._reader.last_error
        if error is not None and error.reason is Reason.VERSION:
            self.close()
            raise LinkError(f'{self.port}: {error.detail}')
        readings = []
        for message in messages:
            if isinstance(message, Sample):
                if self._opening and Status.RESET in message.status:
                    # Sent before the device took our HELLO (or stale, from before we
                    # listened): not answerable, and no anchor for the clock.
                    self.stats.before_greeting += 1
                    continue
                self._opening = False
                readings.append(self._sample(message))
            elif isinstance(message, Identify):
                self._identify_again(message)
        if readings and not self.lockstep:
            self._last_life_ns = self._clock_ns()
        elif not readings and self._clock_ns() - self._last_life_ns > self.silence_timeout * 1e9:
            self._lost(f'no sample for {self.silence_timeout:g} s (cable pulled, board off or '
                       f'hung)')
        return readings

    def wait(self, timeout: float) -> bool:
        """
        Wait up to ``timeout`` s for bytes from the device, without reading them.

        Return whether ``poll`` has something to read (True also when the port failed: ``poll``
        then says why). Another thread may ``command`` meanwhile.
        """
        if self._pending:
            return True
        port = self._serial
        if port is None:
            return True
        try:
            if port.in_waiting:
                return True
            ready, _, _ = select.select([port.fileno()], [], [], timeout)
        except (serial.SerialException, OSError, ValueError, TypeError):
            return True
        return bool(ready)

    def command(self, sequence: int, duties: Sequence[int]) -> bool:
        """
        Answer the sample ``sequence`` with a duty (0..65535) per channel; return if it was sent.

        A sample that carried RESET is not answered (the device had not taken our HELLO yet).
        """
        if not self.is_open or self.identify is None:
            raise LinkError('command: the link is not open')
        duties = tuple(int(d) for d in duties)
        if len(duties) != self.identify.channels:
            raise ValueError(f'the device has {self.identify.channels} channel(s), got '
                             f'{len(duties)} duties')
        if sequence in self._unanswerable:
            return False
        try:
            frame = encode(Command(sequence, duties))
        except ProtocolError as error:
            raise ValueError(str(error)) from None
        self._write(frame)
        self.stats.commands += 1
        self._last_life_ns = self._clock_ns()
        return True

    def command_volts(self, sequence: int, volts: Sequence[float]) -> bool:
        """Answer the sample ``sequence`` with a voltage per channel (through ``calibration``)."""
        return self.command(sequence, [self.calibration.duty(v) for v in volts])

    def drain_events(self) -> list[str]:
        """Return what happened since the last call (resets, re-greetings), one line each."""
        events, self._events = self._events, []
        return events

    # --- Inside -------------------------------------------------------------------------------

    def _port(self) -> Any:
        if self._serial is None:
            raise LinkError('the link is not open')
        return self._serial

    def _hello(self) -> None:
        self._write(b'\x00' + encode(Hello()))
        self._greeted_seen = False
        self._reset_samples = 0

    def _identified(self, identify: Identify) -> None:
        self.identify = identify
        self._opening = True
        self.clock = SampleClock(identify.sample_rate_hz)
        self._newest = None
        self._unanswerable = {}
        self._last_life_ns = self._clock_ns()

    def _identify_again(self, identify: Identify) -> None:
        """Take an IDENTIFY outside the handshake (a reset's, or the answer to a HELLO)."""
        if self.identify is not None and identify.sample_rate_hz != self.identify.sample_rate_hz:
            self._events.append(f'the device now samples at {identify.sample_rate_hz} Hz')
            self.clock = SampleClock(identify.sample_rate_hz)
        self.identify = identify

    def _no_identify(self, port: str, received: bytes) -> str:
        errors = {r.value: n for r, n in self._reader.refused.items() if n}
        what = (', '.join(f'{n} {reason}' for reason, n in errors.items())
                if errors else 'no frame refused')
        decoded = self._reader.frames
        return (f'{port}: no IDENTIFY within {self.handshake_timeout:g} s: received '
                f'{_describe(received)}; {decoded} frame(s) decoded, {what} (not a board of '
                f'this protocol, a wrong baud rate, or no device)')

    def _sample(self, sample: Sample) -> Reading:
        assert self.clock is not None and self.identify is not None
        stats = self.stats
        reset = False
        window = self.identify.command_timeout_periods
        restarted = (self._newest is not None and self._greeted_seen
                     and sequence_delta(sample.sequence, self._newest) < -window)
        if self._greeted_seen and (Status.RESET in sample.status or restarted):
            why = ('the sequence restarted' if restarted else 'RESET in the samples')
            self._events.append(f'device reset detected at sequence {sample.sequence} '
                                f'({why}); greeting it again')
            stats.resets += 1
            reset = True
            self.clock.reset()
            self._newest = None
            self._hello()
        if Status.RESET in sample.status:
            self._unanswerable[sample.sequence] = None
            if len(self._unanswerable) > 256:
                del self._unanswerable[next(iter(self._unanswerable))]
            self._reset_samples += 1
            if self._reset_samples > self.hello_retry:
                self._events.append('the device still has RESET: HELLO again')
                self._hello()
        else:
            self._unanswerable.pop(sample.sequence, None)
            self._greeted_seen = True
        unwrapper = self.clock.unwrapper
        before = unwrapper.newest
        k = sample.sequence if before is None else before + sequence_delta(
            sample.sequence, before % SEQUENCE_MODULUS)
        stamp = self.clock.stamp_ns(sample.sequence, self._clock_ns())
        if before is not None and k <= before:
            stats.late += 1
        stats.lost += unwrapper.gap
        if self._newest is None or sequence_delta(sample.sequence, self._newest) > 0:
            self._newest = sample.sequence
        stats.samples += 1
        stats.held += Status.HELD in sample.status
        stats.timeouts += Status.TIMEOUT in sample.status
        stats.device_refused += Status.REFUSED in sample.status
        cal = self.calibration
        return Reading(sample, k, stamp, cal.position(sample.position),
                       tuple(d / DUTY_FULL for d in sample.duty),
                       tuple(cal.voltage(v) for v in sample.voltage),
                       tuple(cal.current(i) for i in sample.current), reset)

    def _feed(self, data: bytes) -> list[Message]:
        messages = self._reader.feed(data) if data else []
        reader, stats = self._reader, self.stats
        for reason, count in reader.refused.items():
            stats.refused[reason] += count - self._seen_refused[reason]
        self._seen_refused = dict(reader.refused)
        stats.skipped_bytes += reader.skipped_bytes - self._seen_skipped
        self._seen_skipped = reader.skipped_bytes
        return messages

    def _read(self, timeout: float) -> bytes:
        port = self._port()
        try:
            if timeout > 0.0 and not port.in_waiting:
                ready, _, _ = select.select([port.fileno()], [], [], timeout)
                if not ready:
                    return b''
            data = port.read(max(1, port.in_waiting))
        except (serial.SerialException, OSError) as error:
            self._lost(f'the port failed: {error}')
        return bytes(data)

    def _write(self, data: bytes) -> None:
        try:
            self._port().write(data)
        except serial.SerialTimeoutException:
            # Not a loss: pyserial checks its deadline after writing, so a host that stalled
            # for write_timeout within the call gets this for bytes that went out. A device
            # that takes no more bytes sends no samples either: poll's silence says so.
            self.stats.write_timeouts += 1
        except (serial.SerialException, OSError) as error:
            self._lost(f'the port failed: {error}')

    def _lost(self, why: str) -> None:
        port = self.port
        self.close()
        self.stats.losses += 1
        self.last_loss = f'{port}: device lost: {why}'
        raise LinkLost(self.last_loss)
