"""
The serial line protocol between the host and the board (docs/protocol.md), version 1.

ROS-free, standard library only. The same format is implemented in C by firmware/protocol.c;
firmware/test_vectors.txt holds the vectors both must pass.

A frame on the line is ``COBS(type, payload, crc_lo, crc_hi)`` followed by one 0x00 byte: the
CRC is CRC-16/CCITT-FALSE (polynomial 0x1021, initial value 0xFFFF, no reflection, no final
XOR) of the type byte and the payload, sent little-endian; every multi-byte field of a payload
is little-endian too. Types below 0x80 go from the host to the device, the others back:

=============  ======  =====================================================================
message        type    payload (u8 / u16 fields)
=============  ======  =====================================================================
``Hello``      0x01    version u8
``Command``    0x02    sequence u16, duty u16 per channel (1 or 2)
``Identify``   0x81    version u8, firmware u8 x3, sample_rate_hz u16, channels u8,
                       measures u8, adc_bits u8, pwm_bits u8, max_duty u16,
                       command_timeout_periods u16, high_power_duty u16,
                       high_power_periods u16, overcurrent_counts u16
``Sample``     0x82    sequence u16, status u8, position u16, then per channel:
                       duty u16, voltage u16, current u16
=============  ======  =====================================================================

Decoding refuses a frame with a ``ProtocolError`` whose ``reason`` (a ``Reason``) says why;
``FrameReader`` decodes a byte stream, counts what it refuses and resynchronises on the next
0x00. ``SequenceUnwrapper`` and ``SampleClock`` turn the u16 sequence of the samples into a
monotonic sample count and stamps (t0 + k / rate).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import enum
import struct
from typing import ClassVar, Union

PROTOCOL_VERSION = 1
"""The version this module speaks; HELLO and IDENTIFY carry it as their first byte."""
MAX_CHANNELS = 2
"""A device drives 1 or 2 wires (a single wire or an antagonistic pair)."""
NOT_MEASURED = 0xFFFF
"""The value of a reading the device does not take (never a valid ADC count)."""
MAX_FRAME = 64
"""The longest encoded frame (delimiter excluded) a reader accepts, bytes."""
SEQUENCE_MODULUS = 1 << 16
"""Sequences are u16: they wrap after 65536 samples (65.5 s at 1 kHz)."""
DUTY_FULL = 0xFFFF
"""The duty that means 100 % (the PWM output always on)."""
CRC_SIZE = 2


class MessageType(enum.IntEnum):
    """The type byte of each message (high bit set: from the device)."""

    HELLO = 0x01
    COMMAND = 0x02
    IDENTIFY = 0x81
    SAMPLE = 0x82


class Status(enum.IntFlag):
    """The status byte of a SAMPLE: what happened in the period the sample closes."""

    HELD = 0x01
    """The duty of the period was not the answer to the previous sample (none came, or late)."""
    TIMEOUT = 0x02
    """No command accepted for more than command_timeout_periods (or none yet): duty 0."""
    DUTY_LIMITED = 0x04
    """A commanded duty was above max_duty and was clamped to it."""
    HIGH_POWER = 0x08
    """The high-power time limit cut a channel to 0 (until its commanded duty drops)."""
    OVER_CURRENT = 0x10
    """A channel's current exceeded overcurrent_counts: cut to 0 until commanded 0."""
    SENSOR_RANGE = 0x20
    """The position reading is at a rail of the ADC (sensor unplugged or saturated)."""
    RESET = 0x40
    """Not greeted (a HELLO of its version) since the reset or a HELLO of another version."""
    REFUSED = 0x80
    """The device refused a frame since the previous sample (bad frame, version, sequence)."""


class Measures(enum.IntFlag):
    """What the device measures (IDENTIFY's measures): the others read NOT_MEASURED."""

    POSITION = 0x01
    VOLTAGE = 0x02
    CURRENT = 0x04


class Reason(enum.Enum):
    """Why a frame was refused (or bytes skipped)."""

    GARBAGE = 'garbage before the first delimiter'
    TOO_LONG = 'frame too long'
    COBS = 'bad COBS'
    SHORT = 'frame too short'
    CRC = 'bad CRC'
    UNKNOWN_TYPE = 'unknown type'
    LENGTH = 'wrong length'
    VERSION = 'wrong protocol version'
    VALUE = 'value out of range'


class ProtocolError(ValueError):
    """A frame or a message that the protocol refuses; ``reason`` says which rule it broke."""

    def __init__(self, reason: Reason, detail: str) -> None:
        super().__init__(f'{reason.value}: {detail}')
        self.reason = reason
        self.detail = detail


def _check_range(name: str, value: int, low: int, high: int) -> None:
    if not isinstance(value, int) or not low <= value <= high:
        raise ProtocolError(Reason.VALUE, f'{name} must be an integer in {low}..{high}, '
                                          f'got {value!r}')


def _check_channels(name: str, values: tuple[int, ...], channels: int | None = None) -> None:
    if not 1 <= len(values) <= MAX_CHANNELS:
        raise ProtocolError(Reason.VALUE, f'{name} must have 1 or {MAX_CHANNELS} channels, '
                                          f'got {len(values)}')
    if channels is not None and len(values) != channels:
        raise ProtocolError(Reason.VALUE, f'{name} has {len(values)} channels, the duty '
                                          f'{channels}')
    for index, value in enumerate(values):
        _check_range(f'{name}[{index}]', value, 0, 0xFFFF)


# --- CRC and COBS -----------------------------------------------------------------------------

def crc16_update(crc: int, data: bytes) -> int:
    """Return the CRC-16/CCITT-FALSE ``crc`` updated with ``data``."""
    for byte in data:
        x = ((crc >> 8) ^ byte) & 0xFF
        x ^= x >> 4
        crc = ((crc << 8) ^ (x << 12) ^ (x << 5) ^ x) & 0xFFFF
    return crc


def crc16(data: bytes) -> int:
    """Return the CRC-16/CCITT-FALSE of ``data`` (0x29B1 for b'123456789')."""
    return crc16_update(0xFFFF, data)


def cobs_encode(data: bytes) -> bytes:
    """Return the COBS encoding of ``data``: no 0x00 in it, one byte longer per 254 bytes."""
    out = bytearray(b'\x00')
    code_index = 0
    code = 1
    for index, byte in enumerate(data):
        if byte:
            out.append(byte)
            code += 1
        if not byte or (code == 0xFF and index + 1 < len(data)):
            # Close the block: at a zero, or at 254 data bytes if more follow.
            out[code_index] = code
            code_index = len(out)
            out.append(0)
            code = 1
    out[code_index] = code
    return bytes(out)


def cobs_decode(data: bytes) -> bytes:
    """Return the bytes that ``data`` (a COBS encoding, no delimiter) encodes."""
    if not data:
        raise ProtocolError(Reason.COBS, 'an empty encoding (b"" encodes as 01)')
    out = bytearray()
    index = 0
    while index < len(data):
        code = data[index]
        if code == 0:
            raise ProtocolError(Reason.COBS, f'a 0x00 byte at {index}, inside the frame')
        end = index + code
        if end > len(data):
            raise ProtocolError(Reason.COBS, f'the block at {index} (code {code}) runs past '
                                             f'the end of the {len(data)}-byte frame')
        block = data[index + 1:end]
        if 0 in block:
            raise ProtocolError(Reason.COBS, f'a 0x00 byte in the block at {index}')
        out += block
        index = end
        if code != 0xFF and index < len(data):
            out.append(0)
    return bytes(out)


# --- Messages ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class Hello:
    """Host to device: greets it, says the protocol version; the device answers IDENTIFY."""

    TYPE: ClassVar[MessageType] = MessageType.HELLO
    version: int = PROTOCOL_VERSION

    def __post_init__(self) -> None:
        """Refuse a version that is not a u8."""
        _check_range('version', self.version, 0, 0xFF)

    def pack(self) -> bytes:
        """Return the payload."""
        return struct.pack('<B', self.version)

    @classmethod
    def unpack(cls, payload: bytes) -> Hello:
        """Return the message of a payload (any version: the device answers every HELLO)."""
        _check_length(cls.TYPE, payload, (1,))
        return cls(payload[0])


_IDENTIFY = struct.Struct('<B3BHBBBBHHHHH')


@dataclass(frozen=True)
class Identify:
    """Device to host: who it is, its sample rate and its limits (docs/protocol.md)."""

    TYPE: ClassVar[MessageType] = MessageType.IDENTIFY
    version: int
    firmware: tuple[int, int, int]
    """Firmware version: major, minor, patch."""
    sample_rate_hz: int
    channels: int
    """PWM outputs (wires driven): 1 or 2."""
    measures: Measures
    adc_bits: int
    pwm_bits: int
    max_duty: int
    """The device clamps every duty to this (0..65535 = 0..100 %)."""
    command_timeout_periods: int
    """The device holds the last duty for at most this many periods without a command."""
    high_power_duty: int
    """A duty above this is high power ..."""
    high_power_periods: int
    """... allowed for this many periods (net of the periods below it), then 0."""
    overcurrent_counts: int
    """A current reading above this cuts the channel (NOT_MEASURED: no current check)."""

    def __post_init__(self) -> None:
        """Refuse fields out of their range."""
        _check_range('version', self.version, 0, 0xFF)
        if len(self.firmware) != 3:
            raise ProtocolError(Reason.VALUE, f'firmware must be 3 numbers, got {self.firmware}')
        for index, part in enumerate(self.firmware):
            _check_range(f'firmware[{index}]', part, 0, 0xFF)
        _check_range('sample_rate_hz', self.sample_rate_hz, 1, 0xFFFF)
        _check_range('channels', self.channels, 1, MAX_CHANNELS)
        _check_range('measures', int(self.measures), 0, int(Measures(7)))
        _check_range('adc_bits', self.adc_bits, 1, 16)
        _check_range('pwm_bits', self.pwm_bits, 1, 16)
        for name in ('max_duty', 'high_power_duty', 'high_power_periods', 'overcurrent_counts'):
            _check_range(name, getattr(self, name), 0, 0xFFFF)
        _check_range('command_timeout_periods', self.command_timeout_periods, 1, 0xFFFF)
        object.__setattr__(self, 'measures', Measures(self.measures))

    def pack(self) -> bytes:
        """Return the payload."""
        return _IDENTIFY.pack(self.version, *self.firmware, self.sample_rate_hz, self.channels,
                              int(self.measures), self.adc_bits, self.pwm_bits, self.max_duty,
                              self.command_timeout_periods, self.high_power_duty,
                              self.high_power_periods, self.overcurrent_counts)

    @classmethod
    def unpack(cls, payload: bytes) -> Identify:
        """Return the message of a payload; another protocol version is refused first."""
        if payload and payload[0] != PROTOCOL_VERSION:
            raise ProtocolError(Reason.VERSION, f'the device speaks protocol version '
                                                f'{payload[0]}, this host speaks '
                                                f'{PROTOCOL_VERSION}: update the firmware or '
                                                f'the host so that both speak the same')
        _check_length(cls.TYPE, payload, (_IDENTIFY.size,))
        fields = _IDENTIFY.unpack(payload)
        return cls(fields[0], (fields[1], fields[2], fields[3]), fields[4], fields[5],
                   Measures(fields[6]), *fields[7:])


@dataclass(frozen=True)
class Command:
    """Host to device: the duty per channel that answers the sample ``sequence``."""

    TYPE: ClassVar[MessageType] = MessageType.COMMAND
    sequence: int
    duty: tuple[int, ...]
    """0..65535 = 0..100 % per channel (1 or 2 channels)."""

    def __post_init__(self) -> None:
        """Refuse fields out of their range."""
        _check_range('sequence', self.sequence, 0, 0xFFFF)
        object.__setattr__(self, 'duty', tuple(self.duty))
        _check_channels('duty', self.duty)

    def pack(self) -> bytes:
        """Return the payload."""
        return struct.pack(f'<H{len(self.duty)}H', self.sequence, *self.duty)

    @classmethod
    def unpack(cls, payload: bytes) -> Command:
        """Return the message of a payload."""
        _check_length(cls.TYPE, payload, tuple(2 + 2 * n for n in range(1, MAX_CHANNELS + 1)))
        values = struct.unpack(f'<{len(payload) // 2}H', payload)
        return cls(values[0], tuple(values[1:]))


_SAMPLE_HEAD = struct.Struct('<HBH')


@dataclass(frozen=True)
class Sample:
    """
    Device to host, one per period: the sample ``sequence`` and the period it closes.

    ``position`` is read at the tick that starts the sample's period; ``duty`` (what the device
    drove after its limits), ``voltage`` and ``current`` are those of the period before that
    tick, and so are the ``status`` flags. Readings the device does not take are NOT_MEASURED.
    """

    TYPE: ClassVar[MessageType] = MessageType.SAMPLE
    sequence: int
    status: Status
    position: int
    duty: tuple[int, ...]
    voltage: tuple[int, ...]
    current: tuple[int, ...]
    channels: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        """Refuse fields out of their range, or channel counts that differ."""
        _check_range('sequence', self.sequence, 0, 0xFFFF)
        _check_range('status', int(self.status), 0, 0xFF)
        _check_range('position', self.position, 0, 0xFFFF)
        for name in ('duty', 'voltage', 'current'):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        _check_channels('duty', self.duty)
        _check_channels('voltage', self.voltage, len(self.duty))
        _check_channels('current', self.current, len(self.duty))
        object.__setattr__(self, 'status', Status(self.status))
        object.__setattr__(self, 'channels', len(self.duty))

    def pack(self) -> bytes:
        """Return the payload."""
        per_channel = [v for c in zip(self.duty, self.voltage, self.current) for v in c]
        return _SAMPLE_HEAD.pack(self.sequence, int(self.status), self.position) + struct.pack(
            f'<{len(per_channel)}H', *per_channel)

    @classmethod
    def unpack(cls, payload: bytes) -> Sample:
        """Return the message of a payload."""
        _check_length(cls.TYPE, payload,
                      tuple(_SAMPLE_HEAD.size + 6 * n for n in range(1, MAX_CHANNELS + 1)))
        sequence, status, position = _SAMPLE_HEAD.unpack_from(payload)
        values = struct.unpack_from(f'<{(len(payload) - _SAMPLE_HEAD.size) // 2}H', payload,
                                    _SAMPLE_HEAD.size)
        return cls(sequence, Status(status), position, values[0::3], values[1::3], values[2::3])


Message = Union[Hello, Identify, Command, Sample]
"""Any message of the protocol."""

MESSAGES: dict[int, type[Hello] | type[Identify] | type[Command] | type[Sample]] = {
    int(MessageType.HELLO): Hello, int(MessageType.IDENTIFY): Identify,
    int(MessageType.COMMAND): Command, int(MessageType.SAMPLE): Sample}
"""The message class of each type byte."""


def _check_length(kind: MessageType, payload: bytes, lengths: tuple[int, ...]) -> None:
    if len(payload) not in lengths:
        expected = ' or '.join(str(n) for n in lengths)
        raise ProtocolError(Reason.LENGTH, f'{kind.name} has {expected} payload bytes, got '
                                           f'{len(payload)}')


# --- Frames -----------------------------------------------------------------------------------

def encode_frame(kind: int, payload: bytes) -> bytes:
    """Return the frame on the line for a type byte and a payload, delimiter included."""
    body = bytes((kind,)) + payload
    return cobs_encode(body + struct.pack('<H', crc16(body))) + b'\x00'


def encode(message: Message) -> bytes:
    """Return the frame on the line of a message, delimiter included."""
    return encode_frame(message.TYPE, message.pack())


def decode_frame(encoded: bytes) -> Message:
    """Return the message of one frame (the bytes between two delimiters), or raise."""
    if len(encoded) > MAX_FRAME:
        raise ProtocolError(Reason.TOO_LONG, f'{len(encoded)} bytes, at most {MAX_FRAME}')
    body = cobs_decode(encoded)
    if len(body) < 1 + CRC_SIZE:
        raise ProtocolError(Reason.SHORT, f'{len(body)} bytes decoded: not even a type and a '
                                          f'CRC')
    expected = crc16(body[:-CRC_SIZE])
    (received,) = struct.unpack_from('<H', body, len(body) - CRC_SIZE)
    if received != expected:
        raise ProtocolError(Reason.CRC, f'received 0x{received:04X}, computed 0x{expected:04X}')
    kind = body[0]
    if kind not in MESSAGES:
        raise ProtocolError(Reason.UNKNOWN_TYPE, f'type 0x{kind:02X}')
    return MESSAGES[kind].unpack(body[1:-CRC_SIZE])


class FrameReader:
    """
    Decode a byte stream into messages; count, skip and resynchronise on what it refuses.

    ``feed(data)`` returns the messages completed by ``data`` (any split of the stream gives
    the same messages). A refused frame is counted in ``refused`` by reason, its bytes in
    ``skipped_bytes``, and ``last_error`` keeps the ``ProtocolError``; reading goes on at the
    next 0x00. Unless ``synchronised``, the bytes before the first 0x00 are counted as garbage
    (a reader that starts mid-stream would see the tail of a frame). Empty frames (two 0x00 in
    a row) are skipped without counting: a sender may send 0x00 to flush a partial frame.
    """

    def __init__(self, max_frame: int = MAX_FRAME, synchronised: bool = False) -> None:
        self.max_frame = max_frame
        self.synchronised = synchronised
        self.frames = 0
        """Messages decoded."""
        self.refused: dict[Reason, int] = dict.fromkeys(Reason, 0)
        """Frames refused (and, for GARBAGE, runs of bytes skipped), by reason."""
        self.skipped_bytes = 0
        """Bytes not part of a decoded message (delimiters excluded)."""
        self.last_error: ProtocolError | None = None
        self._buffer = bytearray()
        self._dropped = 0  # bytes of a frame already too long

    def feed(self, data: bytes) -> list[Message]:
        """Return the messages that ``data`` completes, in order."""
        messages: list[Message] = []
        start = 0
        while start <= len(data):
            end = data.find(0, start)
            chunk = data[start:] if end < 0 else data[start:end]
            if self._dropped or len(self._buffer) + len(chunk) > self.max_frame:
                self._dropped += len(self._buffer) + len(chunk)
                self._buffer.clear()
            else:
                self._buffer += chunk
            if end < 0:
                break
            message = self._frame()
            if message is not None:
                messages.append(message)
            start = end + 1
        return messages

    @property
    def errors(self) -> int:
        """Return how many frames were refused (garbage runs excluded)."""
        return sum(n for reason, n in self.refused.items() if reason is not Reason.GARBAGE)

    def _frame(self) -> Message | None:
        """Decode the frame that a delimiter has just ended, or count its refusal."""
        frame, dropped = bytes(self._buffer), self._dropped
        self._buffer.clear()
        self._dropped = 0
        if not self.synchronised:
            self.synchronised = True
            if frame or dropped:
                self._refuse(ProtocolError(Reason.GARBAGE, f'{len(frame) + dropped} bytes'),
                             len(frame) + dropped)
            return None
        if dropped:
            self._refuse(ProtocolError(Reason.TOO_LONG, f'{dropped} bytes, at most '
                                                        f'{self.max_frame}'), dropped)
            return None
        if not frame:
            return None
        try:
            message = decode_frame(frame)
        except ProtocolError as error:
            self._refuse(error, len(frame))
            return None
        self.frames += 1
        return message

    def _refuse(self, error: ProtocolError, size: int) -> None:
        self.refused[error.reason] += 1
        self.skipped_bytes += size
        self.last_error = error


# --- Sequences and stamps ---------------------------------------------------------------------

def sequence_delta(newer: int, older: int) -> int:
    """Return newer - older for u16 sequences, in -32768..32767 (across the wrap)."""
    delta = (newer - older) % SEQUENCE_MODULUS
    return delta - SEQUENCE_MODULUS if delta >= SEQUENCE_MODULUS // 2 else delta


class SequenceUnwrapper:
    """
    Turn u16 sample sequences into a monotonic sample count k (the first one seen as is).

    A sequence within half the range after the newest one seen moves forward (across the wrap);
    one before it (a duplicate, a reordered sample) is mapped to its earlier k and does not
    move the newest. ``gap`` is the number of samples the last forward step skipped (lost on
    the line or by the device). After a device reset (SAMPLE status RESET) call ``reset()``.
    """

    def __init__(self) -> None:
        self.newest: int | None = None
        """The largest k returned so far."""
        self.gap = 0
        """Samples skipped by the last call (0 when sequences are consecutive)."""
        self.lost = 0
        """Samples skipped since the start or the last reset."""

    def unwrap(self, sequence: int) -> int:
        """Return the sample count k of a u16 sequence."""
        _check_range('sequence', sequence, 0, 0xFFFF)
        if self.newest is None:
            self.newest = sequence
            self.gap = 0
            return sequence
        k = self.newest + sequence_delta(sequence, self.newest % SEQUENCE_MODULUS)
        self.gap = max(0, k - self.newest - 1)
        self.lost += self.gap
        self.newest = max(self.newest, k)
        return k

    def reset(self) -> None:
        """Forget the sequences seen: the next one starts the count again."""
        self.newest = None
        self.gap = 0
        self.lost = 0


class SampleClock:
    """
    Stamp samples from the device's clock: sample k is at t0 + k / rate (integer ns).

    The device keeps time: samples are evenly spaced by its clock whatever the latency of the
    link. ``t0`` is anchored on the first sample (its arrival time less k / rate) and then fixed,
    so stamps stay evenly spaced; ``offset_ns`` (arrival less stamp) shows the latency plus
    the drift of the device's oscillator against the host's (up to 0.5 % with an Uno's
    ceramic resonator). After a device reset call ``reset()`` to anchor again.
    """

    def __init__(self, rate_hz: int) -> None:
        _check_range('rate_hz', rate_hz, 1, 0xFFFF)
        self.rate_hz = rate_hz
        self.unwrapper = SequenceUnwrapper()
        self.t0_ns: int | None = None
        self.offset_ns = 0
        """Arrival less stamp of the last sample, ns."""

    def _elapsed_ns(self, k: int) -> int:
        return (k * 1_000_000_000 + self.rate_hz // 2) // self.rate_hz

    def stamp_ns(self, sequence: int, arrival_ns: int) -> int:
        """Return the stamp of the sample ``sequence`` that arrived at ``arrival_ns``."""
        k = self.unwrapper.unwrap(sequence)
        if self.t0_ns is None:
            self.t0_ns = arrival_ns - self._elapsed_ns(k)
        stamp = self.t0_ns + self._elapsed_ns(k)
        self.offset_ns = arrival_ns - stamp
        return stamp

    def reset(self) -> None:
        """Anchor t0 again on the next sample (after a device reset)."""
        self.unwrapper.reset()
        self.t0_ns = None
        self.offset_ns = 0
