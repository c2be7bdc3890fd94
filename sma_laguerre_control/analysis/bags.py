"""
Reading a rosbag2 bag (mcap or sqlite3) into the controller's signals, with rosbags (ROS-free).

The topics and the weights layout are those of ``contract``; a re-published stamp counts
once, a refused reference (out of band or not finite) is counted and left out.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..contract import (
    COMMAND, float64_data, float64_multiarray, joint_state_first, MEASUREMENT, nanoseconds,
    REFERENCE, REFERENCE_STAMPED, SELF_SENSING, stamp_nanoseconds, TYPES, unpack_weights,
    WEIGHTS, WEIGHTS_OFFSET)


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
    from rosbags.highlevel import AnyReader
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such bag')
    try:
        unclosed = _unclosed(path)
    except OSError as error:
        raise BagError(f'{path}: cannot read the bag ({error.strerror or error})') from None
    if unclosed:
        raise BagError(unclosed)
    names = {key: topic_name(namespace, name) for key, name in (
        ('measurement', measurement), ('reference', reference), ('command', command),
        ('weights', weights), ('reference_stamped', reference_stamped),
        ('self_sensing', self_sensing))}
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
                if c.msgtype == EXPECTED_TYPES[key]:
                    wanted.append(c)
                else:
                    wrong_type[key] = c.msgtype
            if names['measurement'] not in {c.topic for c in wanted}:
                if 'measurement' in wrong_type:
                    raise BagError(f'{path}: the measurement topic {names["measurement"]} is '
                                   f'{wrong_type["measurement"]}, not '
                                   f'{EXPECTED_TYPES["measurement"]}')
                raise BagError(f'{path}: no measurement topic {names["measurement"]} '
                               f'(topics: {", ".join(sorted(counts)) or "none"})')
            by_topic = {c.topic: c for c in wanted}

            def take(topic: str, stamp: int, raw: bytes) -> None:
                key = key_of[topic]
                row = _fast_row(key, raw, stamp)
                if row is None:
                    row = _deserialised_row(reader, key, by_topic[topic].msgtype, raw, stamp)
                    if row is None:
                        unreadable[topic] = unreadable.get(topic, 0) + 1
                        return
                series[key].append(row)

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


def write_csv(signals: BagSignals, path: str | Path) -> Path:
    """
    Write the bag's signals aligned per sample as CSV; return the path.

    Columns: ``time`` (s from the first sample), ``stamp`` (the sample's header stamp, s),
    ``reference`` (m, in force at the sample; empty without one), ``output`` (m), ``applied``
    (V, over the period before the sample), ``command`` (V, the last one received at or before
    the sample's stamp; empty before the first), and ``c_0`` .. ``c_(N-1)`` (the weights
    identified from that sample; empty where none was).
    """
    import csv
    out = Path(path)
    time = signals.time
    n = time.size
    columns: list[tuple[str, np.ndarray]] = [
        ('time', time - time[0] if n else time), ('stamp', time),
        ('reference', signals.reference if signals.reference is not None
         else np.full(n, np.nan)),
        ('output', signals.output), ('applied', signals.applied)]
    command = np.full(n, np.nan)
    if signals.command is not None and signals.command_time is not None and n:
        index = np.searchsorted(signals.command_time, time, side='right') - 1
        command[index >= 0] = signals.command[index[index >= 0]]
    columns.append(('command', command))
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
            columns.append((f'c_{i}', column))
    with out.open('w', newline='') as handle:
        writer = csv.writer(handle)
        writer.writerow([name for name, _ in columns])
        for row in zip(*(values for _, values in columns)):
            writer.writerow(['' if not np.isfinite(v) else repr(float(v)) for v in row])
    return out
