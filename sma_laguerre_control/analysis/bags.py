"""
Reading a rosbag2 bag (mcap or sqlite3) into the controller's signals, with rosbags (ROS-free).

The topics and the weights layout are those of ``contract``; a re-published stamp counts
once, a refused reference (out of band or not finite) is counted and left out. ``read_bag``
reads a bag of one joint (``BagSignals``), ``read_joints`` one of several (``HandSignals``:
a ``BagSignals`` per joint); ``bag_joints`` tells them apart.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
import math
from pathlib import Path
import struct
from typing import Any, cast

import numpy as np

from ..contract import (
    COMMAND, float64_data, float64_multiarray, JOINT_COMMANDS, JOINT_REFERENCES,
    joint_state_fields, joint_state_first, JOINTS_LABEL, MEASUREMENT, nanoseconds, REFERENCE,
    REFERENCE_STAMPED, SELF_SENSING, stamp_nanoseconds, TYPES, unpack_weights, WEIGHT_LABEL,
    WEIGHTS, WEIGHTS_OFFSET, WIRE_VOLTAGES)


class BagError(ValueError):
    """A bag that cannot be read or holds no measurement; the message says why."""


REFERENCE_RANGE = (-0.002, 0.0055)
"""
References accepted by default (m): the widest band of the controllers in config/ (rig A
[0, 5.5] mm, rig B [-2, 2] mm; test_bags.py checks it against the files). A reference outside
it, or not finite, is one the controller refused (see read_bag).
"""


EXPECTED_TYPES = {key: TYPES[topic] for key, topic in (
    ('measurement', MEASUREMENT), ('reference', REFERENCE), ('command', COMMAND),
    ('weights', WEIGHTS), ('reference_stamped', REFERENCE_STAMPED),
    ('self_sensing', SELF_SENSING))}
"""The message type of each signal read (``contract.TYPES``)."""


@dataclass
class BagSignals:
    """The controller's signals from a bag, one row per measurement sample."""

    time: np.ndarray
    """Sample times (header stamps), s."""
    output: np.ndarray
    """Measured displacement, m."""
    applied: np.ndarray
    """Input applied over the period before each sample (JointState effort), V."""
    reference: np.ndarray | None
    """
    Reference in force at each sample, m; None: no topic, or no accepted reference.

    From reference_stamped where the bag has it (lockstep with the reference_generator: each
    message names the sample it is for), else from reference by the bag's receive times.
    """
    command_time: np.ndarray | None
    command: np.ndarray | None
    """voltage_command by receive time, V; None: no topic."""
    weights_time: np.ndarray | None
    """Sample time each weights message was identified from, s."""
    weights: np.ndarray | None
    """Laguerre weights, shape (messages, N); None: no topic."""
    topics: dict[str, int]
    """Message counts per topic in the bag."""
    missing: list[str]
    """Topics looked for and not found (or of another type: then named with it)."""
    duplicates: dict[str, int] = field(default_factory=dict)
    """Repeated stamps dropped per topic (the first message of each stamp is kept)."""
    refused_references: int = 0
    """References not finite or outside the accepted range, ignored as the controller does."""
    unreadable: dict[str, int] = field(default_factory=dict)
    """Messages skipped per topic: they do not deserialise, or hold no position."""
    wire_resistance: np.ndarray | None = None
    """
    The wire resistance measured at each sample, ohm (self_sensing's effort: V / I - R_lead,
    matched by stamp; NaN where none was); None: no self_sensing topic (optional).
    """


def topic_name(namespace: str, name: str) -> str:
    """Return a topic name resolved in a namespace (absolute names as they are)."""
    if name.startswith('/'):
        return name
    prefix = namespace.strip('/')
    return f'/{prefix}/{name}' if prefix else f'/{name}'


def _first_of_each(keys: np.ndarray) -> np.ndarray:
    """Return the indices of the first occurrence of each key, in their original order."""
    _, first = np.unique(keys, return_index=True)
    return np.sort(first)


def _seconds(ns: np.ndarray) -> np.ndarray:
    """Return integer nanosecond stamps as float seconds, computed as sec + nanosec 1e-9."""
    return (ns // 1_000_000_000) + (ns % 1_000_000_000) * 1e-9


def _unclosed(path: Path) -> str | None:
    """Return why a bag directory is not a closed bag, or None if it has its metadata.yaml."""
    if not path.is_dir() or (path / 'metadata.yaml').exists():
        return None
    if any(p.suffix in ('.mcap', '.db3') for p in path.iterdir()):
        return (f'{path}: no metadata.yaml: the recording was not closed (recorder killed?); '
                f'run `sma-reindex {path}` to recover it, then analyze it')
    return f'{path}: not a bag (no metadata.yaml, no .mcap or .db3 file)'


def _fast_row(key: str, raw: bytes, stamp: int) -> tuple | None:
    """
    Return read_bag's row of one message from its raw CDR bytes, or None: deserialise it.

    The raw readers of ``contract`` (joint_state_first, float64_data, float64_multiarray) give
    what deserialising gives, to the bit, for the little-endian messages every ROS 2 writer
    makes; deserialising 960 000 messages with rosbags took half of the demo's analysis. None
    (rosbags deserialises it, and a damaged message is counted unreadable there): big endian,
    a layout past the end, and a NaN position or effort (which may be an empty one: then the
    message holds no sample). A message whose other fields are damaged (a frame_id that is not
    UTF-8) but whose layout holds is read: the numbers taken are intact.
    """
    if key == 'measurement' or key == 'reference_stamped' or key == 'self_sensing':
        first = joint_state_first(raw)
        if first is None:
            return None
        sec, nanosec, position, effort = first
        if key == 'self_sensing':
            return None if effort != effort else (nanoseconds(sec, nanosec), effort)
        if position != position:
            return None
        if key == 'measurement':
            return nanoseconds(sec, nanosec), position, effort
        return nanoseconds(sec, nanosec), position
    if key == 'weights':
        array = float64_multiarray(raw)
        if array is None:
            return None
        offset, values = array
        time, weight_values = unpack_weights(offset, values)
        stamped = offset >= WEIGHTS_OFFSET
        return [time if stamped else stamp * 1e-9, *weight_values], stamped
    value = float64_data(raw)
    return None if value is None else (stamp * 1e-9, value)


def _deserialised_row(reader: Any, key: str, msgtype: str, raw: bytes,
                      stamp: int) -> tuple | None:
    """Return read_bag's row of a message rosbags deserialises; None if it is unreadable."""
    try:
        m: Any = reader.deserialize(raw, msgtype)
        if key == 'self_sensing':
            if not len(m.effort):
                return None  # no effort
            return stamp_nanoseconds(m.header.stamp), float(m.effort[0])
        if key in ('reference_stamped', 'measurement'):
            if not len(m.position):
                return None  # no position
            row: tuple = (stamp_nanoseconds(m.header.stamp), float(m.position[0]))
            if key == 'measurement':
                row += (float(m.effort[0]) if len(m.effort) else math.nan,)
            return row
        if key == 'weights':
            offset = m.layout.data_offset
            sample_time, weight_values = unpack_weights(offset, [float(x) for x in m.data])
            stamped = offset >= WEIGHTS_OFFSET
            return [sample_time if stamped else stamp * 1e-9, *weight_values], stamped
        return stamp * 1e-9, float(m.data)
    except Exception:  # noqa: B902 (damaged data: rosbags raises many kinds)
        return None


def _read_mcap_file(path: Path, reader: Any, wanted: list, counts: dict[str, int],
                    take: Callable[[str, int, bytes], None]) -> bool:
    """
    Give ``take`` the wanted messages of a one-file mcap bag in file order; False if not.

    *Decision*: rosbags' reader merges the chunks' messages one by one through a heap, where
    reindex's ``McapSource`` streams them in file order, several times faster on a bag of a
    whole protocol. Its result is used only where it is rosbags' result: one .mcap file
    without per-message compression, every record readable, the message count of every
    topic the bag's summary's, and the log times in order (as a recorder writes them). Any
    other bag, or one of those checks failing after the reading, returns False: rosbags reads
    it, and what ``take`` was given is to be dropped.
    """
    from rosbags.rosbag2 import Reader
    from .reindex import McapSource
    if path.is_dir():
        files = [p for p in path.iterdir() if p.suffix in ('.mcap', '.db3')]
        inner = reader.readers[0] if len(reader.readers) == 1 else None
        if (len(files) != 1 or files[0].suffix != '.mcap' or not isinstance(inner, Reader)
                or inner.compression_mode not in ('', 'none')):
            return False
        file = files[0]
    elif path.suffix == '.mcap':
        file = path
    else:
        return False
    types = {c.topic: c.msgtype for c in wanted}
    seen: dict[str, int] = {}
    last = -2**63
    source = McapSource(file)
    for topic, stamp, raw in source.messages():
        name = topic.name
        if stamp < last:
            return False
        last = stamp
        seen[name] = seen.get(name, 0) + 1
        if types.get(name) == topic.msgtype:
            take(name, stamp, raw)
    return not source.problems and not source.malformed and all(
        seen.get(topic, 0) == count for topic, count in counts.items())


def _read_series(path: Path, names: dict[str, str], expected: dict[str, str],
                 row: Callable[[Any, str, str, bytes, int], Any]) -> tuple[
                     dict[str, list], dict[str, int], dict[str, int], dict[str, str]]:
    """
    Read the wanted topics of a bag into rows; return (series, counts, unreadable, wrong type).

    ``names`` maps each key to its topic (the key ``measurement`` is required), ``expected``
    each key to its message type; ``row(reader, key, msgtype, raw, stamp)`` makes a message's
    row, None for an unreadable one (counted per topic). What read_bag and read_joints share:
    the bag opened (BagError for one missing, not closed, corrupt or without a measurement),
    one .mcap file streamed in file order (``_read_mcap_file``), else rosbags' reader.
    """
    from rosbags.highlevel import AnyReader
    if not path.exists():
        raise BagError(f'{path}: no such bag')
    try:
        unclosed = _unclosed(path)
    except OSError as error:
        raise BagError(f'{path}: cannot read the bag ({error.strerror or error})') from None
    if unclosed:
        raise BagError(unclosed)
    series: dict[str, list] = {key: [] for key in names}
    unreadable: dict[str, int] = {}
    wrong_type: dict[str, str] = {}
    try:
        with AnyReader([path]) as reader:
            counts = {c.topic: c.msgcount for c in reader.connections}
            key_of = {topic: key for key, topic in names.items()}
            wanted = []
            for c in reader.connections:
                key = key_of.get(c.topic)
                if key is None:
                    continue
                if c.msgtype == expected[key]:
                    wanted.append(c)
                else:
                    wrong_type[key] = c.msgtype
            if names['measurement'] not in {c.topic for c in wanted}:
                if 'measurement' in wrong_type:
                    raise BagError(f'{path}: the measurement topic {names["measurement"]} is '
                                   f'{wrong_type["measurement"]}, not '
                                   f'{expected["measurement"]}')
                raise BagError(f'{path}: no measurement topic {names["measurement"]} '
                               f'(topics: {", ".join(sorted(counts)) or "none"})')
            by_topic = {c.topic: c for c in wanted}

            def take(topic: str, stamp: int, raw: bytes) -> None:
                key = key_of[topic]
                made = row(reader, key, by_topic[topic].msgtype, raw, stamp)
                if made is None:
                    unreadable[topic] = unreadable.get(topic, 0) + 1
                    return
                series[key].append(made)

            if not _read_mcap_file(path, reader, wanted, counts, take):
                for each in series.values():  # (what the fast reader took, if anything)
                    each.clear()
                unreadable.clear()
                for connection, stamp, raw in reader.messages(connections=wanted):
                    take(connection.topic, stamp, raw)
    except BagError:
        raise
    except Exception as error:  # noqa: B902 (rosbags raises several kinds for broken files)
        hint = f'; `sma-reindex --force {path}` recovers what is readable' if path.is_dir() else ''
        raise BagError(f'{path}: cannot read the bag ({type(error).__name__}: '
                       f'{" ".join(str(error).split())}); it may be truncated or corrupt'
                       f'{hint}') from None
    if not series['measurement']:
        raise BagError(f'{path}: the measurement topic {names["measurement"]} is empty'
                       + (' (no message of it is readable)' if unreadable else ''))
    return series, counts, unreadable, wrong_type


def read_bag(path: str | Path, namespace: str = '', measurement: str = MEASUREMENT,
             reference: str = REFERENCE, command: str = COMMAND, weights: str = WEIGHTS,
             reference_stamped: str = REFERENCE_STAMPED,
             reference_range: tuple[float, float] = REFERENCE_RANGE,
             self_sensing: str = SELF_SENSING) -> BagSignals:
    """
    Read the controller's topics from a rosbag2 bag: a directory (mcap or sqlite3) or a file.

    Relative topic names are taken in ``namespace``. The measurement topic (JointState) is
    required; the others are read when present and listed in ``missing`` otherwise (but
    reference_stamped and self_sensing, which a graph may lack: then None in the signals).

    A sample published twice (a lockstep plant re-publishes one after a timeout; the weights
    and reference_stamped of a sample may repeat too) counts once: the first message of each
    stamp is kept, and the repeats dropped are counted in ``duplicates``. A reference that is
    not finite or lies outside ``reference_range`` (m) is ignored, as the controller refuses it:
    the last accepted one stays in force (before the first accepted one: the first accepted
    one); they are counted in ``refused_references``. A message that does not deserialise is
    skipped and counted in ``unreadable``.

    Raises
    ------
    BagError
        If the bag cannot be opened or read (missing, not closed, corrupt, truncated), or has
        no measurement.

    """
    path = Path(path)
    names = {key: topic_name(namespace, name) for key, name in (
        ('measurement', measurement), ('reference', reference), ('command', command),
        ('weights', weights), ('reference_stamped', reference_stamped),
        ('self_sensing', self_sensing))}

    def row(reader: Any, key: str, msgtype: str, raw: bytes, stamp: int) -> tuple | None:
        made = _fast_row(key, raw, stamp)
        return made if made is not None else _deserialised_row(reader, key, msgtype, raw, stamp)

    series, counts, unreadable, wrong_type = _read_series(path, names, EXPECTED_TYPES, row)
    duplicates: dict[str, int] = {}

    def unique(key: str, stamps: np.ndarray) -> np.ndarray:
        keep = _first_of_each(stamps)
        if keep.size < stamps.size:
            duplicates[names[key]] = int(stamps.size - keep.size)
        return keep

    ns = np.array([row[0] for row in series['measurement']], dtype=np.int64)
    values = np.array([row[1:] for row in series['measurement']], dtype=float)
    keep = unique('measurement', ns)
    ns, values = ns[keep], values[keep]
    order = np.argsort(ns, kind='stable')
    sample_ns = ns[order]
    time = _seconds(sample_ns)
    output, applied = values[order, 0], values[order, 1]
    low, high = reference_range
    refused = 0

    def accepted(r: np.ndarray) -> np.ndarray:
        nonlocal refused
        good = np.isfinite(r[:, 1]) & (r[:, 1] >= low) & (r[:, 1] <= high)
        refused += int(np.count_nonzero(~good))
        return r[good]

    ref = None
    if series['reference_stamped']:
        stamped_ns = np.array([row[0] for row in series['reference_stamped']], dtype=np.int64)
        keep = unique('reference_stamped', stamped_ns)
        r = accepted(np.column_stack([
            _seconds(stamped_ns), [row[1] for row in series['reference_stamped']]])[keep])
        if r.size:
            r = r[np.argsort(r[:, 0], kind='stable')]
            # the stamps are sample times (ns in the bag, floats here): match within a microsecond
            index = np.searchsorted(r[:, 0], time + 1e-6, side='right') - 1
            ref = r[np.clip(index, 0, None), 1]
    if ref is None and series['reference']:
        r = accepted(np.array(series['reference'], dtype=float))
        if r.size:
            index = np.searchsorted(r[:, 0], time, side='right') - 1
            ref = r[np.clip(index, 0, None), 1]  # before the first message: the first value
    cmd_t = cmd = None
    if series['command']:
        commands = np.array(series['command'], dtype=float)
        cmd_t, cmd = commands[:, 0], commands[:, 1]
    w_t = w = None
    if series['weights']:
        rows = series['weights']
        width = max(len(row[0]) for row in rows)
        odd = sum(len(row[0]) != width for row in rows)
        if odd:  # a damaged message
            unreadable[names['weights']] = unreadable.get(names['weights'], 0) + odd
            rows = [row for row in rows if len(row[0]) == width]
        w_all = np.array([row[0] for row in rows], dtype=float)
        stamped = np.array([row[1] for row in rows], dtype=bool)
        keep = np.flatnonzero(~stamped)  # stamped by receipt: no repeats to find
        if stamped.any():  # repeats: the same sample time (data[0]) more than once
            keep = np.sort(np.concatenate([keep, np.flatnonzero(stamped)[
                unique('weights', w_all[stamped, 0])]]))
        w_t, w = w_all[keep, 0], w_all[keep, 1:]
    sensed = None
    if series['self_sensing']:
        sensing_ns = np.array([row[0] for row in series['self_sensing']], dtype=np.int64)
        kept = unique('self_sensing', sensing_ns)
        resistance = np.array([row[1] for row in series['self_sensing']], dtype=float)[kept]
        sensing_ns = sensing_ns[kept]
        by_stamp = np.argsort(sensing_ns, kind='stable')
        sensing_ns, resistance = sensing_ns[by_stamp], resistance[by_stamp]
        # each message carries the stamp of its joint_states sample: match them exactly
        index = np.clip(np.searchsorted(sensing_ns, sample_ns), 0, sensing_ns.size - 1)
        sensed = np.where(sensing_ns[index] == sample_ns, resistance[index], math.nan)
    missing = [names[k] + (f' ({wrong_type[k]}, not {EXPECTED_TYPES[k]})' if k in wrong_type
                           else '')
               for k in ('reference', 'command', 'weights') if not series[k]]
    return BagSignals(time, output, applied, ref, cmd_t, cmd, w_t, w, counts, missing,
                      duplicates, refused, unreadable, sensed)


HAND_EXPECTED_TYPES = {key: TYPES[topic] for key, topic in (
    ('measurement', MEASUREMENT), ('commands', JOINT_COMMANDS), ('weights', WEIGHTS),
    ('references', JOINT_REFERENCES), ('reference_stamped', REFERENCE_STAMPED),
    ('wires', WIRE_VOLTAGES))}
"""The message type of each signal read_joints reads (``contract.TYPES``)."""


@dataclass
class HandSignals:
    """
    The signals of a bag of several joints: one ``BagSignals`` per joint, on the same samples.

    Each joint's ``BagSignals`` holds its output, applied input, reference, command and
    weights, and its own ``refused_references``; ``topics``, ``missing``, ``duplicates`` and
    ``unreadable`` are the bag's, the same in every joint's and here.
    """

    joints: dict[str, BagSignals]
    """Each joint's signals by its name, in the order of joint_states' names."""
    wire_time: np.ndarray | None
    """Receive time of each wire_voltages message, s; None: no topic."""
    wire_voltages: np.ndarray | None
    """The W wire voltages of each message, shape (messages, W), V, in wire order (each
    joint's wires in joint order); None: no topic."""
    topics: dict[str, int]
    """Message counts per topic in the bag."""
    missing: list[str]
    """Topics looked for and not found (or of another type: then named with it)."""
    duplicates: dict[str, int] = field(default_factory=dict)
    """Repeated stamps dropped per topic (the first message of each stamp is kept)."""
    unreadable: dict[str, int] = field(default_factory=dict)
    """Messages skipped per topic: they do not deserialise, or do not hold every joint."""

    @property
    def names(self) -> tuple[str, ...]:
        """Return the joints' names, in joint order."""
        return tuple(self.joints)

    @property
    def time(self) -> np.ndarray:
        """Return the sample times (header stamps), s: every joint's."""
        return next(iter(self.joints.values())).time

    @property
    def refused_references(self) -> dict[str, int]:
        """Return the references refused per joint (not finite or out of range)."""
        return {name: signals.refused_references for name, signals in self.joints.items()}


_UINT32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')


def _names_at(raw: bytes) -> int:
    """Return the byte offset of the names of a little-endian CDR JointState (past frame_id)."""
    return 4 + ((12 + _UINT32.unpack_from(raw, 12)[0] + 3) & ~3)


def _names_block(raw: bytes) -> bytes | None:
    """
    Return the CDR bytes of a JointState's names (count, lengths, text), or None.

    A sequence of strings delimits itself, so a message whose bytes at ``_names_at`` begin
    with these holds the same names, with no string decoded. None for what
    ``joint_state_fields`` does not read (big endian, damaged).
    """
    if joint_state_fields(raw) is None:
        return None
    start = _names_at(raw)
    at = start  # the body offset past the count (the body starts at byte 4)
    for _ in range(_UINT32.unpack_from(raw, start)[0]):
        at = (at + 3) & ~3
        at += 4 + _UINT32.unpack_from(raw, 4 + at)[0]
    return raw[start:4 + at]


def _names_key(raw: bytes) -> bytes:
    """
    Return the names of a JointState that ``_names_block`` read, without their padding.

    The padding between the strings is whatever the serialiser left there (rclpy does not
    clear it), so two publishers of the same names may differ in those bytes only.
    """
    start = _names_at(raw)
    at = start
    parts = [raw[start:start + 4]]
    for _ in range(_UINT32.unpack_from(raw, start)[0]):
        at = (at + 3) & ~3
        length = _UINT32.unpack_from(raw, 4 + at)[0]
        parts.append(raw[4 + at:8 + at + length])
        at += 4 + length
    return b''.join(parts)


def _names_of(raw: bytes) -> tuple[str, ...] | None:
    """Return the names of a JointState ``joint_state_fields`` reads, decoded; else None."""
    if joint_state_fields(raw) is None:
        return None
    key = _names_key(raw)
    names, at = [], 4
    try:
        while at < len(key):
            length = _UINT32.unpack_from(key, at)[0]
            names.append(key[at + 4:at + 3 + length].decode())  # less the NUL
            at += 4 + length
    except (UnicodeDecodeError, struct.error):
        return None
    return tuple(names)


class _JointRows:
    """
    Make read_joints' row of each message; keep the joints of joint_states and check them.

    The first joint_states message with a position is deserialised: its names are the joints
    (K), and the CDR bytes of its names the template the others are compared with, bytes to
    bytes. A message whose names are those bytes is read raw (``joint_state_fields``: K
    positions and efforts, one unpack each); any other is deserialised, and one that names
    other joints stops the reading (BagError). reference_stamped and joint_references of the
    K joints in order are read raw too; others (a subset, another order) deserialised, their
    names kept for read_joints to match. Rows:

    - measurement: (stamp ns, y_0 .. y_(K-1), u_0 .. u_(K-1)), efforts NaN if the message has
      none;
    - reference_stamped, references: (ns, names or None for the K joints in order, positions);
      ns the header stamp (reference_stamped) or the receive time (references);
    - commands, wires: (receive time s, values past data_offset);
    - weights: (sample time s, stamped, weights): as read_bag's; the first readable message is
      deserialised once more for its layout (``weights_layout``).

    Receive times are read as the samples' stamps are (``_seconds``), so that a message
    received at a sample's stamp is in force at that sample, to the bit.
    """

    def __init__(self, path: Path, topic: str) -> None:
        self.path = path
        self.topic = topic
        self.names: tuple[str, ...] | None = None
        self.block: bytes | None = None
        self.block_raw = b''  # the message the block is of
        self.key: bytes | None = None  # its names without padding (``_names_key``)
        self.values = struct.Struct('<0d')
        self.nans: tuple[float, ...] = ()
        self.weights_layout: tuple[list[tuple[str, int]], int] | None = None
        """(label and size of each dimension, the number of weights) of the first message."""

    def __call__(self, reader: Any, key: str, msgtype: str, raw: bytes,
                 stamp: int) -> tuple | None:
        """Return the row of one message; None if it is unreadable."""
        if key == 'measurement':
            return self._measurement(reader, msgtype, raw)
        if key in ('reference_stamped', 'references'):
            return self._reference(reader, key, msgtype, raw, stamp)
        return self._array(reader, key, msgtype, raw, stamp)

    def _raw(self, raw: bytes) -> tuple[tuple[int, int, int], tuple[int, int, int]] | None:
        """Return the fields of a message that names the K joints in order, else None."""
        if self.block is None:
            return None
        fields = joint_state_fields(raw)
        if fields is None or fields[1][0] != len(self.nans):
            return None
        at = _names_at(raw)
        if raw[at:at + len(self.block)] == self.block:
            return fields
        if self.key is None:
            self.key = _names_key(self.block_raw)
        return fields if _names_key(raw) == self.key else None  # another padding

    def _measurement(self, reader: Any, msgtype: str, raw: bytes) -> tuple | None:
        fields = self._raw(raw)
        if fields is not None and fields[1][2] in (0, len(self.nans)):
            (at_position, _, at_effort), (_, _, efforts) = fields
            sec, nanosec = _STAMP.unpack_from(raw, 4)
            return (nanoseconds(sec, nanosec), *self.values.unpack_from(raw, at_position),
                    *(self.values.unpack_from(raw, at_effort) if efforts else self.nans))
        try:
            m: Any = reader.deserialize(raw, msgtype)
            names = tuple(str(name) for name in m.name)
            position = [float(x) for x in m.position]
            effort = [float(x) for x in m.effort]
            ns = stamp_nanoseconds(m.header.stamp)
        except Exception:  # noqa: B902 (damaged data: rosbags raises many kinds)
            return None
        if self.names is None:
            if not position or len(position) != len(names):
                return None  # no position, or not one per name: no joints to take
            self.names = names
            self.values = struct.Struct(f'<{len(names)}d')
            self.nans = (math.nan,) * len(names)
        elif names != self.names:
            raise BagError(
                f'{self.path}: the joints of {self.topic} change within the bag: '
                f'{", ".join(self.names)}, then {", ".join(names) or "none"} (stamp '
                f'{ns * 1e-9:.3f} s); analyze reads a bag of one set of joints')
        if self.block is None:
            self.block = _names_block(raw)
            self.block_raw = raw
        if len(position) != len(names) or len(effort) not in (0, len(names)):
            return None
        return (ns, *position, *(effort or self.nans))

    def _reference(self, reader: Any, key: str, msgtype: str, raw: bytes,
                   stamp: int) -> tuple | None:
        fields = self._raw(raw)
        if fields is not None:
            if key == 'reference_stamped':
                sec, nanosec = _STAMP.unpack_from(raw, 4)
                stamp = nanoseconds(sec, nanosec)
            return stamp, None, self.values.unpack_from(raw, fields[0][0])
        names_of = _names_of(raw) if self.block is None else None
        if names_of:  # before the first sample: by its names, read raw as well
            (at_position, _, _), (positions, _, _) = cast(Any, joint_state_fields(raw))
            if positions != len(names_of):
                return None
            if key == 'reference_stamped':
                sec, nanosec = _STAMP.unpack_from(raw, 4)
                stamp = nanoseconds(sec, nanosec)
            return stamp, names_of, struct.unpack_from(f'<{positions}d', raw, at_position)
        try:
            m: Any = reader.deserialize(raw, msgtype)
            names = tuple(str(name) for name in m.name)
            position = tuple(float(x) for x in m.position)
            if key == 'reference_stamped':
                stamp = stamp_nanoseconds(m.header.stamp)
        except Exception:  # noqa: B902 (damaged data: rosbags raises many kinds)
            return None
        if not position or len(position) != len(names):
            return None
        return stamp, names, position

    def _array(self, reader: Any, key: str, msgtype: str, raw: bytes,
               stamp: int) -> tuple | None:
        array = float64_multiarray(raw)
        dims: list[tuple[str, int]] = []
        if array is None or (key == 'weights' and self.weights_layout is None):
            try:
                m: Any = reader.deserialize(raw, msgtype)
                array = m.layout.data_offset, tuple(float(x) for x in m.data)
                if key == 'weights':
                    dims = [(str(d.label), int(d.size)) for d in m.layout.dim]
            except Exception:  # noqa: B902 (damaged data: rosbags raises many kinds)
                return None
        offset, values = array
        received = (stamp // 1_000_000_000) + (stamp % 1_000_000_000) * 1e-9  # as _seconds
        if key != 'weights':
            return received, values[offset:]
        time, weights = unpack_weights(offset, values)
        if self.weights_layout is None:
            self.weights_layout = dims, len(weights)
        stamped = offset >= WEIGHTS_OFFSET
        return (time if stamped else received), stamped, tuple(weights)


def _joint_references(rows: list, joints: tuple[str, ...]) -> tuple[
        np.ndarray, np.ndarray, np.ndarray]:
    """Return (ns, set points (M, K), given (M, K)) of read_joints' reference rows."""
    ns = np.fromiter((row[0] for row in rows), dtype=np.int64, count=len(rows))
    values = np.full((len(rows), len(joints)), math.nan)
    given = np.zeros(values.shape, dtype=bool)
    ordered = np.fromiter((row[1] is None for row in rows), dtype=bool, count=len(rows))
    if ordered.any():
        values[ordered] = np.array([row[2] for row in rows if row[1] is None], dtype=float)
        given[ordered] = True
    index = {name: k for k, name in enumerate(joints)}
    for i in np.flatnonzero(~ordered):  # a subset or another order: by name (few)
        for name, value in zip(rows[i][1], rows[i][2]):
            if name in index:
                values[i, index[name]] = value
                given[i, index[name]] = True
    return ns, values, given


def _weights_layout(path: Path, topic: str, measurement: str, joints: int,
                    layout: tuple[list[tuple[str, int]], int]) -> int:
    """
    Return N, the weights per joint, from the first weights message's layout; else BagError.

    ``contract.weights_dimensions``: dims ``joints`` (K) then ``laguerre_weight`` (N), K N
    weights (one joint: the one ``laguerre_weight`` dimension); a message without dims is
    taken if its weights split evenly over the joints.
    """
    dims, count = layout
    order = count // joints if joints else 0
    if dims:
        wanted = [(WEIGHT_LABEL, order)] if joints == 1 else [(JOINTS_LABEL, joints),
                                                              (WEIGHT_LABEL, order)]
        good = dims == wanted and count == joints * order and order > 0
        what = 'dims ' + ', '.join(f'{label or "(no label)"} {size}' for label, size in dims)
    else:
        good = order > 0 and count == joints * order
        what = 'no dims'
    if not good:
        raise BagError(f'{path}: the weights layout of {topic} ({what}; {count} weights) does '
                       f'not match the {joints} joints of {measurement}')
    return order


def read_joints(path: str | Path, namespace: str = '', measurement: str = MEASUREMENT,
                commands: str = JOINT_COMMANDS, weights: str = WEIGHTS,
                references: str = JOINT_REFERENCES, reference_stamped: str = REFERENCE_STAMPED,
                wire_voltages: str = WIRE_VOLTAGES,
                reference_range: tuple[float, float] = REFERENCE_RANGE) -> HandSignals:
    """
    Read a bag of several joints (``contract``, the second table): one BagSignals per joint.

    The joints are the names of joint_states (its first message with a position). Per joint:
    the output and applied input (position[k], effort[k]), the reference (from
    reference_stamped where the bag has one for the joint, else from joint_references by
    receive time: each message sets the joints it names, the others keep theirs), the command
    (joint_commands[k] by receive time) and the weights (C_k of laguerre_weights); the wire
    voltages for the hand. Repeated stamps count once, refused references (not finite, outside
    ``reference_range``) are counted per joint and left out, damaged messages are counted, all
    as read_bag does.

    Raises
    ------
    BagError
        As read_bag; and if joint_states names other joints within the bag, if joint_commands
        holds no message of K commands, or if the weights layout does not match the joints.

    """
    path = Path(path)
    names = {key: topic_name(namespace, name) for key, name in (
        ('measurement', measurement), ('commands', commands), ('weights', weights),
        ('references', references), ('reference_stamped', reference_stamped),
        ('wires', wire_voltages))}
    rows = _JointRows(path, names['measurement'])
    series, counts, unreadable, wrong_type = _read_series(path, names, HAND_EXPECTED_TYPES,
                                                          rows)
    joints = cast(tuple[str, ...], rows.names)  # a measurement row was made: the names are known
    count = len(joints)
    duplicates: dict[str, int] = {}

    def unique(key: str, stamps: np.ndarray) -> np.ndarray:
        keep = _first_of_each(stamps)
        if keep.size < stamps.size:
            duplicates[names[key]] = int(stamps.size - keep.size)
        return keep

    def drop(key: str, bad: int) -> None:
        if bad:
            unreadable[names[key]] = unreadable.get(names[key], 0) + bad

    measured = series['measurement']
    ns = np.fromiter((row[0] for row in measured), dtype=np.int64, count=len(measured))
    values = np.array([row[1:] for row in measured], dtype=float).reshape(len(measured),
                                                                          2 * count)
    keep = unique('measurement', ns)
    ns, values = ns[keep], values[keep]
    order = np.argsort(ns, kind='stable')
    time = _seconds(ns[order])
    output, applied = values[order, :count], values[order, count:]
    low, high = reference_range
    refused = [0] * count
    stamped = received = None
    if series['reference_stamped']:
        stamped_ns, stamped_values, stamped_given = _joint_references(
            series['reference_stamped'], joints)
        keep = unique('reference_stamped', stamped_ns)
        stamped = _seconds(stamped_ns[keep]), stamped_values[keep], stamped_given[keep]
    if series['references']:
        received_ns, received_values, received_given = _joint_references(
            series['references'], joints)
        received = _seconds(received_ns), received_values, received_given
    reference: list[np.ndarray | None] = []
    for k in range(count):
        ref = None
        for source, margin in ((stamped, 1e-6), (received, 0.0)):
            if source is None or ref is not None:
                continue
            at, value = source[0][source[2][:, k]], source[1][source[2][:, k], k]
            good = np.isfinite(value) & (value >= low) & (value <= high)
            refused[k] += int(np.count_nonzero(~good))
            at, value = at[good], value[good]
            if at.size:
                by_time = np.argsort(at, kind='stable')
                # stamped: sample times, matched within a microsecond; received: the last one
                # received by the sample (before the first: the first value)
                index = np.searchsorted(at[by_time], time + margin, side='right') - 1
                ref = value[by_time][np.clip(index, 0, None)]
        reference.append(ref)
    cmd_t = cmd = None
    if series['commands']:
        taken = [row for row in series['commands'] if len(row[1]) == count]
        if not taken:
            raise BagError(f'{path}: {names["commands"]} holds {len(series["commands"][0][1])} '
                           f'commands a message, not one per joint ({count} joints in '
                           f'{names["measurement"]})')
        drop('commands', len(series['commands']) - len(taken))
        cmd_t = np.array([row[0] for row in taken], dtype=float)
        cmd = np.array([row[1] for row in taken], dtype=float)
    w_t = w = None
    per_joint = 0
    if series['weights']:
        # set with the first weights row
        layout = cast(tuple[list[tuple[str, int]], int], rows.weights_layout)
        per_joint = _weights_layout(path, names['weights'], names['measurement'], count,
                                    layout)
        taken = [row for row in series['weights'] if len(row[2]) == layout[1]]
        drop('weights', len(series['weights']) - len(taken))
        w_all = np.array([(row[0], *row[2]) for row in taken], dtype=float)
        is_stamped = np.array([row[1] for row in taken], dtype=bool)
        keep = np.flatnonzero(~is_stamped)  # stamped by receipt: no repeats to find
        if is_stamped.any():  # repeats: the same sample time (data[0]) more than once
            keep = np.sort(np.concatenate([keep, np.flatnonzero(is_stamped)[
                unique('weights', w_all[is_stamped, 0])]]))
        w_t, w = w_all[keep, 0], w_all[keep, 1:]
    wire_t = wire = None
    if series['wires']:
        widths = [len(row[1]) for row in series['wires']]
        width = max(set(widths), key=widths.count)  # the most common: others are damaged
        taken = [row for row in series['wires'] if len(row[1]) == width]
        drop('wires', len(series['wires']) - len(taken))
        wire_t = np.array([row[0] for row in taken], dtype=float)
        wire = np.array([row[1] for row in taken], dtype=float).reshape(len(taken), width)

    def named(key: str) -> str:
        return names[key] + (f' ({wrong_type[key]}, not {HAND_EXPECTED_TYPES[key]})'
                             if key in wrong_type else '')

    missing = [named(key) for key in ('commands', 'weights', 'wires') if not series[key]]
    if not series['references'] and not series['reference_stamped']:
        missing.insert(0, named('references'))
    signals = {}
    for k, name in enumerate(joints):
        signals[name] = BagSignals(
            time, output[:, k].copy(), applied[:, k].copy(), reference[k], cmd_t,
            None if cmd is None else cmd[:, k].copy(), w_t,
            None if w is None else w[:, k * per_joint:(k + 1) * per_joint].copy(), counts,
            missing, duplicates, refused[k], unreadable)
    return HandSignals(signals, wire_t, wire, counts, missing, duplicates, unreadable)


def bag_joints(path: str | Path, namespace: str = '',
               measurement: str = MEASUREMENT) -> tuple[tuple[str, ...], frozenset[str]]:
    """
    Return the joints of a bag's first joint_states message with a position, and its topics.

    The first message with a position per name; what ``analyze`` looks at to choose read_bag
    (one joint) or read_joints (several). No joints when none of the first hundred messages
    reads; no joints and no topics for a bag that does not open (read_bag then says why).
    """
    from rosbags.highlevel import AnyReader
    topic = topic_name(namespace, measurement)
    try:
        with AnyReader([Path(path)]) as reader:
            topics = frozenset(c.topic for c in reader.connections)
            wanted = [c for c in reader.connections
                      if c.topic == topic and c.msgtype == EXPECTED_TYPES['measurement']]
            for tries, (connection, _, raw) in enumerate(reader.messages(connections=wanted)):
                if tries == 100:
                    break
                try:
                    m: Any = reader.deserialize(raw, connection.msgtype)
                except Exception:  # noqa: B902 (damaged data: rosbags raises many kinds)
                    continue
                if len(m.position) and len(m.position) == len(m.name):
                    return tuple(str(name) for name in m.name), topics
            return (), topics
    except Exception:  # noqa: B902 (a bag that does not open: read_bag says why)
        return (), frozenset()


def _csv_columns(signals: BagSignals, prefix: str = '') -> list[tuple[str, np.ndarray]]:
    """Return write_csv's columns of one joint past time and stamp, names after a prefix."""
    time = signals.time
    n = time.size
    columns: list[tuple[str, np.ndarray]] = [
        (f'{prefix}reference', signals.reference if signals.reference is not None
         else np.full(n, np.nan)),
        (f'{prefix}output', signals.output), (f'{prefix}applied', signals.applied)]
    command = np.full(n, np.nan)
    if signals.command is not None and signals.command_time is not None and n:
        index = np.searchsorted(signals.command_time, time, side='right') - 1
        command[index >= 0] = signals.command[index[index >= 0]]
    columns.append((f'{prefix}command', command))
    if signals.weights is not None and signals.weights_time is not None:
        stamps = np.round(signals.weights_time * 1e9).astype(np.int64)
        wanted = np.round(time * 1e9).astype(np.int64)
        index = np.searchsorted(stamps, wanted)
        inside = index < stamps.size
        found = np.zeros(n, dtype=bool)
        found[inside] = stamps[index[inside]] == wanted[inside]
        for i in range(signals.weights.shape[1]):
            column = np.full(n, np.nan)
            column[found] = signals.weights[index[found], i]
            columns.append((f'{prefix}c_{i}', column))
    return columns


CSV_ROWS = 10_000
"""Rows formatted at a time by the CSV writer (a bound on the text held)."""


def _write_columns(path: str | Path, columns: list[tuple[str, np.ndarray]]) -> Path:
    """
    Write columns as CSV: a header, one row per sample, ``repr`` of each finite value.

    Empty where a value is not finite. What ``csv.writer`` writes for these rows (numbers need
    no quoting), formatted a block of rows at a time with one join per row.
    """
    import csv
    out = Path(path)
    values = [np.asarray(column, dtype=float) for _, column in columns]
    rows = values[0].size if values else 0
    with out.open('w', newline='') as handle:
        csv.writer(handle).writerow([name for name, _ in columns])
        for start in range(0, rows, CSV_ROWS):
            texts = []
            for column in values:
                block = column[start:start + CSV_ROWS]
                texts.append([repr(v) if good else '' for v, good in
                              zip(block.tolist(), np.isfinite(block).tolist())])
            handle.writelines(','.join(row) + '\r\n' for row in zip(*texts))
    return out


def write_csv(signals: BagSignals, path: str | Path) -> Path:
    """
    Write the bag's signals aligned per sample as CSV; return the path.

    Columns: ``time`` (s from the first sample), ``stamp`` (the sample's header stamp, s),
    ``reference`` (m, in force at the sample; empty without one), ``output`` (m), ``applied``
    (V, over the period before the sample), ``command`` (V, the last one received at or before
    the sample's stamp; empty before the first), and ``c_0`` .. ``c_(N-1)`` (the weights
    identified from that sample; empty where none was).
    """
    time = signals.time
    return _write_columns(path, [('time', time - time[0] if time.size else time),
                                 ('stamp', time), *_csv_columns(signals)])


def write_joints_csv(hand: HandSignals, path: str | Path,
                     joints: tuple[str, ...] | None = None) -> Path:
    """
    Write a bag of several joints aligned per sample as CSV; return the path.

    ``time`` and ``stamp``, then each joint's columns of ``write_csv`` named after it
    (``<joint>_reference``, ``<joint>_output``, ``<joint>_applied``, ``<joint>_command``,
    ``<joint>_c_0`` ..), joint after joint, for ``joints`` (default: all, in joint order).
    """
    time = hand.time
    columns = [('time', time - time[0] if time.size else time), ('stamp', time)]
    for name in joints or hand.names:
        columns += _csv_columns(hand.joints[name], f'{name}_')
    return _write_columns(path, columns)
