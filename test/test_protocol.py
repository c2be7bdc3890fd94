"""The serial line protocol (hardware.protocol): the shared vectors, round trips, refusals."""

import dataclasses
from pathlib import Path
import random
import re

import pytest
from sma_laguerre_control.hardware import protocol
from sma_laguerre_control.hardware.protocol import (
    cobs_decode, cobs_encode, Command, crc16, decode_frame, encode, encode_frame, FrameReader,
    Hello, Identify, Measures, NOT_MEASURED, PROTOCOL_VERSION, ProtocolError, Reason, Sample,
    SampleClock, sequence_delta, SequenceUnwrapper, Status)

ROOT = Path(__file__).resolve().parents[1]
VECTORS = ROOT / 'firmware' / 'test_vectors.txt'
PROTOCOL_DOC = ROOT / 'docs' / 'protocol.md'

REASONS = {'cobs': Reason.COBS, 'short': Reason.SHORT, 'crc': Reason.CRC,
           'type': Reason.UNKNOWN_TYPE, 'length': Reason.LENGTH, 'version': Reason.VERSION,
           'value': Reason.VALUE, 'long': Reason.TOO_LONG, 'garbage': Reason.GARBAGE}
"""The reason names of the vectors file."""
CLASSES = {'hello': Hello, 'identify': Identify, 'command': Command, 'sample': Sample}


def parse_bytes(token):
    """Return the bytes of a vectors token (hex chunks joined by '.', XX*N, XX-YY, '-')."""
    if token == '-':
        return b''
    out = bytearray()
    for chunk in token.split('.'):
        if re.fullmatch(r'[0-9a-f]{2}\*\d+', chunk):
            out += bytes.fromhex(chunk[:2]) * int(chunk[3:])
        elif re.fullmatch(r'[0-9a-f]{2}-[0-9a-f]{2}', chunk):
            out += bytes(range(int(chunk[:2], 16), int(chunk[3:], 16) + 1))
        else:
            out += bytes.fromhex(chunk)
    return bytes(out)


def vectors(path=VECTORS):
    """Return [(line number, tokens)] of the vectors file."""
    found = []
    for number, line in enumerate(path.read_text().splitlines(), 1):
        if line.strip() and not line.startswith('#'):
            found.append((number, line.split()))
    return found


def message_of(name, fields):
    """Return the message a vector's name and name=value fields describe."""
    values = {}
    for item in fields:
        key, _, text = item.partition('=')
        numbers = tuple(int(v, 0) for v in text.split(','))
        values[key] = numbers if key in ('firmware', 'duty', 'voltage', 'current') else (
            numbers[0])
    return CLASSES[name](**values)


def outcomes(data, synchronised):
    """Return what a reader makes of each delimiter of data, as the vectors name it."""
    reader = FrameReader(synchronised=synchronised)
    found = []
    for piece in re.findall(b'[^\x00]*\x00', data):
        before = dict(reader.refused)
        messages = reader.feed(piece)
        refused = [r for r in Reason if reader.refused[r] != before[r]]
        if messages:
            found += [f'ok:{type(m).__name__.lower()}' for m in messages]
        elif refused:
            found += [name for name, r in REASONS.items() if r in refused]
        else:
            found.append('empty')
    return found


def check_vector(tokens):
    """Raise AssertionError unless this module's protocol passes the vector."""
    kind = tokens[0]
    if kind == 'crc16':
        assert crc16(parse_bytes(tokens[1])) == int(tokens[2], 16), 'crc16 differs'
    elif kind == 'cobs':
        data, encoded = parse_bytes(tokens[1]), parse_bytes(tokens[2])
        assert cobs_encode(data) == encoded, 'COBS encoding differs'
        assert cobs_decode(encoded) == data, 'COBS decoding differs'
    elif kind == 'frame':
        message, frame = message_of(tokens[1], tokens[2:-1]), parse_bytes(tokens[-1])
        assert encode(message) == frame, 'the encoded frame differs'
        assert decode_frame(frame[:-1]) == message, 'the decoded message differs'
        assert FrameReader(synchronised=True).feed(frame) == [message]
    elif kind == 'refuse':
        frame = parse_bytes(tokens[2])
        assert [o for o in outcomes(frame, True) if o != 'empty'] == [tokens[1]], (
            f'not refused for {tokens[1]}: {outcomes(frame, True)}')
        if frame.count(0) == 1 and REASONS[tokens[1]] is not Reason.TOO_LONG:
            with pytest.raises(ProtocolError) as refusal:
                decode_frame(frame[:-1])
            assert refusal.value.reason is REASONS[tokens[1]]
    elif kind == 'stream':
        assert outcomes(parse_bytes(tokens[2]), False) == tokens[1].split(','), (
            'stream outcomes differ')
    else:
        raise AssertionError(f'unknown vector {kind}')


@pytest.mark.parametrize('tokens', [t for _, t in vectors()],
                         ids=[f'line{n}-{t[0]}' for n, t in vectors()])
def test_vector(tokens):
    check_vector(tokens)


def test_the_vector_check_fails_on_a_wrong_vector():
    wrong = [['crc16', '31-39', '29b2'], ['cobs', '00', '0102'],
             ['frame', 'hello', 'version=1', '0501011f3f00'], ['refuse', 'crc', '05112200'],
             ['stream', 'garbage,ok:hello', '0501011f3e00']]
    for tokens in wrong:
        with pytest.raises(AssertionError):
            check_vector(tokens)


def test_the_vectors_cover_every_message_reason_and_long_run():
    found = vectors()
    kinds = {t[0] for _, t in found}
    assert kinds == {'crc16', 'cobs', 'frame', 'refuse', 'stream'}
    assert {t[1] for _, t in found if t[0] == 'frame'} == set(CLASSES)
    refused = {t[1] for _, t in found if t[0] == 'refuse'}
    assert refused == set(REASONS) - {'garbage'}
    assert any('garbage' in t[1] for _, t in found if t[0] == 'stream')
    runs = {len(parse_bytes(t[1])) for _, t in found if t[0] == 'cobs'}
    assert {0, 1, 253, 254, 255, 256, 508, 509} <= runs
    assert ['crc16', '31-39', '29b1'] in [t for _, t in found]  # the check value of the CRC
    channel_counts = {(t[1], len(message_of(t[1], t[2:-1]).duty)) for _, t in found
                      if t[0] == 'frame' and t[1] in ('command', 'sample')}
    assert channel_counts == {('command', 1), ('command', 2), ('sample', 1), ('sample', 2)}


# --- Round trips ------------------------------------------------------------------------------

def random_message(rng):
    kind = rng.choice(list(CLASSES))
    channels = rng.randint(1, 2)

    def u16s():
        return tuple(rng.choice((0, 0xFFFF, rng.randrange(0x10000))) for _ in range(channels))

    if kind == 'hello':
        return Hello(rng.randrange(256))
    if kind == 'identify':
        return Identify(PROTOCOL_VERSION, (rng.randrange(256), rng.randrange(256), 0),
                        rng.randint(1, 0xFFFF), channels, Measures(rng.randrange(8)),
                        rng.randint(1, 16), rng.randint(1, 16), rng.randrange(0x10000),
                        rng.randint(1, 0xFFFF), rng.randrange(0x10000), rng.randrange(0x10000),
                        rng.randrange(0x10000))
    if kind == 'command':
        return Command(rng.randrange(0x10000), u16s())
    return Sample(rng.randrange(0x10000), Status(rng.randrange(256)), rng.randrange(0x10000),
                  u16s(), u16s(), u16s())


def test_cobs_round_trips_random_data():
    rng = random.Random(11)
    for _ in range(2000):
        length = rng.choice((rng.randrange(12), rng.randrange(600)))
        zeros = rng.random()
        data = bytes(0 if rng.random() < zeros else rng.randrange(1, 256) for _ in range(length))
        encoded = cobs_encode(data)
        assert 0 not in encoded
        assert len(encoded) <= len(data) + len(data) // 254 + 1
        assert cobs_decode(encoded) == data


def test_messages_round_trip_through_frames_and_any_split_of_the_stream():
    rng = random.Random(12)
    messages = [random_message(rng) for _ in range(500)]
    stream = b''.join(encode(m) for m in messages)
    for m in messages[:50]:
        assert decode_frame(encode(m)[:-1]) == m
    reader = FrameReader(synchronised=True)
    got, index = [], 0
    while index < len(stream):
        step = rng.choice((1, 2, 7, 64, 300))
        got += reader.feed(stream[index:index + step])
        index += step
    assert got == messages
    assert reader.frames == 500 and reader.errors == 0 and reader.skipped_bytes == 0


def test_the_reader_resynchronises_after_garbage_and_corrupted_bytes():
    rng = random.Random(13)
    messages = [random_message(rng) for _ in range(400)]
    stream, expected, refusals = bytearray(), [], 0
    for m in messages:
        frame = bytearray(encode(m))
        fault = rng.random()
        if fault < 0.1:  # one byte changed (never into a 0x00: that is the next case)
            i = rng.randrange(len(frame) - 1)
            frame[i] = rng.choice([v for v in range(1, 256) if v != frame[i]])
            refusals += 1
        elif fault < 0.15:  # a 0x00 inside: two broken frames
            frame.insert(rng.randrange(1, len(frame) - 1), 0)
            refusals += 2
        elif fault < 0.2:  # a byte lost
            del frame[rng.randrange(len(frame) - 1)]
            refusals += 1
        else:
            expected.append(m)
        if rng.random() < 0.1:  # garbage between frames, ended by a delimiter
            frame += bytes(rng.randrange(256) for _ in range(rng.randrange(1, 100))) + b'\x00'
        stream += frame
    reader = FrameReader(synchronised=True)
    assert reader.feed(bytes(stream)) == expected  # every intact frame, and nothing else
    assert reader.frames == len(expected) < len(messages)
    assert reader.errors >= refusals > 0  # garbage adds its own refusals
    assert reader.last_error is not None and reader.skipped_bytes > 0


def test_a_reader_that_starts_mid_frame_skips_to_the_first_delimiter():
    frame = encode(Command(9, (1000,)))
    reader = FrameReader()
    assert reader.feed(frame[4:] + frame + frame) == [Command(9, (1000,))] * 2
    assert reader.refused[Reason.GARBAGE] == 1 and reader.errors == 0
    assert reader.skipped_bytes == len(frame) - 5


def test_a_frame_longer_than_the_limit_is_refused_and_the_next_one_read():
    reader = FrameReader(synchronised=True)
    hello = encode(Hello())
    got = reader.feed(b'\x42' * 1000 + b'\x00' + hello)
    assert got == [Hello()] and reader.refused[Reason.TOO_LONG] == 1
    assert reader.skipped_bytes == 1000
    assert len(reader._buffer) == 0  # nothing of the long frame was kept


# --- Refusals ---------------------------------------------------------------------------------

def test_refusals_say_why():
    with pytest.raises(ProtocolError, match='version 2, this host speaks 1'):
        decode_frame(encode_frame(0x81, b'\x02' + bytes(19))[:-1])
    with pytest.raises(ProtocolError, match='COMMAND has 4 or 6 payload bytes, got 3'):
        decode_frame(encode_frame(0x02, b'\x00\x00\x00')[:-1])
    with pytest.raises(ProtocolError, match='type 0x03'):
        decode_frame(encode_frame(0x03, b'')[:-1])
    with pytest.raises(ProtocolError, match=r'bad CRC: received 0x'):
        decode_frame(b'\x03\x01\x02\x02\x03')
    with pytest.raises(ProtocolError, match='runs past the end'):
        cobs_decode(b'\x05\x11')
    with pytest.raises(ProtocolError, match='inside the frame'):
        cobs_decode(b'\x02\x11\x00')
    with pytest.raises(ProtocolError, match='empty'):
        cobs_decode(b'')


def test_messages_refuse_values_out_of_range():
    bad = [lambda: Hello(256), lambda: Command(0, ()), lambda: Command(0, (1, 2, 3)),
           lambda: Command(65536, (0,)), lambda: Command(0, (-1,)),
           lambda: Sample(0, Status(0), 0, (0,), (0, 0), (0,)),
           lambda: Sample(0, Status(0), 70000, (0,), (0,), (0,)),
           lambda: Identify(1, (0, 1), 1000, 1, Measures(7), 10, 8, 1, 1, 1, 1, 1),
           lambda: Identify(1, (0, 1, 0), 1000, 3, Measures(7), 10, 8, 1, 1, 1, 1, 1),
           lambda: Identify(1, (0, 1, 0), 1000, 1, Measures(7), 10, 8, 1, 0, 1, 1, 1)]
    for make in bad:
        with pytest.raises(ProtocolError) as refusal:
            make()
        assert refusal.value.reason is Reason.VALUE


def test_messages_are_frozen_and_typed():
    sample = Sample(1, 0x41, 5, [1], [2], [3])
    assert sample.status == Status.HELD | Status.RESET and isinstance(sample.status, Status)
    assert sample.duty == (1,) and sample.channels == 1
    with pytest.raises(dataclasses.FrozenInstanceError):
        sample.position = 3  # type: ignore[misc]


# --- Sizes on the line and the link budget of docs/protocol.md ---------------------------------

def wire_bytes(message):
    return len(encode(message))


def test_frame_sizes_and_the_link_budget_are_those_of_the_doc():
    one, two = (0,), (0, 0)
    sizes = {
        'HELLO': (1, wire_bytes(Hello())),
        'IDENTIFY': (20, wire_bytes(Identify(1, (0, 1, 0), 1000, 1, Measures(7), 10, 8, 1, 1,
                                             1, 1, 1))),
        'COMMAND, 1 channel': (4, wire_bytes(Command(0, one))),
        'COMMAND, 2 channels': (6, wire_bytes(Command(0, two))),
        'SAMPLE, 1 channel': (11, wire_bytes(Sample(0, Status(0), 0, one, one, one))),
        'SAMPLE, 2 channels': (17, wire_bytes(Sample(0, Status(0), 0, two, two, two))),
    }
    # Frames under 254 bytes: exactly type + payload + CRC, one COBS byte and the delimiter.
    for payload, size in sizes.values():
        assert size == 1 + payload + 2 + 1 + 1
    rows = {}
    for line in PROTOCOL_DOC.read_text().splitlines():
        match = re.fullmatch(r'\| (\w+(?:, \d channels?)?) \| (\d+) \| (\d+) \| (\S+) \| '
                             r'(\S+) \| (\S+) \|', line.strip())
        if match:
            rows[match.group(1)] = match.groups()[1:]
    assert set(rows) == set(sizes), 'docs/protocol.md: the budget table lists other frames'
    for name, (payload, size) in sizes.items():
        load_115200 = size * 10 * 1000 / 115200
        load_1m = size * 10 * 1000 / 1_000_000
        expected = (str(payload), str(size), f'{size * 10}', f'{load_115200:.0%}',
                    f'{load_1m:.0%}')
        if name in ('HELLO', 'IDENTIFY'):  # once, not per sample
            expected = expected[:3] + ('-', '-')
        assert rows[name] == expected, f'docs/protocol.md, budget row {name}'


# --- Sequences and stamps ---------------------------------------------------------------------

def test_sequence_delta_is_signed_across_the_wrap():
    assert sequence_delta(0, 65535) == 1 and sequence_delta(65535, 0) == -1
    assert sequence_delta(100, 90) == 10 and sequence_delta(32767, 0) == 32767
    assert sequence_delta(32768, 0) == -32768


def test_the_unwrapper_counts_across_the_wrap_and_reports_gaps():
    unwrapper = SequenceUnwrapper()
    ks = [unwrapper.unwrap(s % 65536) for s in range(65530, 65540)]
    assert ks == list(range(65530, 65540)) and unwrapper.lost == 0
    assert unwrapper.unwrap(5) == 65541 and unwrapper.gap == 1  # 65540 (4) was lost
    assert unwrapper.unwrap(4) == 65540 and unwrapper.newest == 65541  # late: not newest
    assert unwrapper.unwrap(10) == 65546 and unwrapper.gap == 4 and unwrapper.lost == 5
    k = 65546
    for _ in range(3 * 65536 // 1000):  # several wraps in steps of 1000
        k += 1000
        assert unwrapper.unwrap(k % 65536) == k
    unwrapper.reset()
    assert unwrapper.unwrap(3) == 3 and unwrapper.lost == 0


def test_the_clock_maps_sequence_k_to_t0_plus_k_over_the_rate():
    clock = SampleClock(1000)
    arrival = 5_000_000_000
    assert clock.stamp_ns(65000, arrival) == arrival  # anchored on the first sample
    t0 = arrival - 65_000_000_000
    assert clock.t0_ns == t0
    # Across the wrap, whatever the latency: the device's period, not the arrival.
    assert clock.stamp_ns(10, arrival + 999_000_000) == t0 + 65546 * 1_000_000
    assert clock.offset_ns == arrival + 999_000_000 - (t0 + 65546 * 1_000_000)
    clock.reset()
    assert clock.stamp_ns(0, 7) == 7
    third = SampleClock(3)
    third.stamp_ns(0, 0)
    stamps = [third.stamp_ns(k, 0) for k in (1, 2, 3)]
    assert stamps == [333_333_333, 666_666_667, 1_000_000_000]


def test_the_module_needs_nothing_but_the_standard_library():
    source = Path(protocol.__file__).read_text()
    imported = set(re.findall(r'^(?:from|import) (\w+)', source, re.MULTILINE))
    assert imported <= {'__future__', 'dataclasses', 'enum', 'struct', 'typing'}
    assert NOT_MEASURED == 0xFFFF and PROTOCOL_VERSION == 1
