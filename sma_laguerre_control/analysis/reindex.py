"""
Recover a bag that its recorder did not close (SIGKILL, power loss, full disk).

A recorder that dies leaves a bag directory without metadata.yaml, with an mcap file that
lacks its summary and footer (or an sqlite3 file whose last transaction was not committed),
and rosbag2 readers (rosbags, ``ros2 bag``, ``analyze``) refuse it. As ``ros2 bag reindex``
does, ``reindex`` makes it whole again:

- mcap: the records of each .mcap file are streamed from its start (schemas, channels,
  messages, and chunks, decompressed if compressed, lz4 or zstd, and checked against their
  CRC where they have one) to the end of the data: the footer, or the first record that runs
  past the end of the file (the truncation), where reading stops cleanly. A chunk that does
  not decompress or fails its CRC is skipped, and said so.
- sqlite3: the topics, message_definitions and messages tables are read from a copy of each
  .db3 file taken with its -journal or -wal, so that sqlite rolls an interrupted transaction
  back in the copy, never in the original, up to the first row that cannot be read.

The messages, with their topics, types, message definitions, offered QoS and timestamps, are
written as a complete rosbag2 bag (version 9, the same storage) into BAG, in place of the
damaged files. Each damaged file is kept beside it, renamed ``<file>.damaged`` (an sqlite3
journal follows its database: ``<file>.damaged-journal``, so that the pair stays
consistent), and so is an old metadata.yaml. The new bag is first written to a temporary
directory beside BAG, so that a failure leaves BAG as it was. Prints how many messages of
each topic were recovered, what stopped the reading and where the originals are.

A bag that opens as it is (metadata.yaml and a readable storage file) is left alone, unless
``--force``. Exit codes: 0 recovered or nothing to do; 2 bad input (no such bag, no storage
file, nothing readable), with one line on stderr.
"""

from __future__ import annotations

from binascii import crc32
from collections.abc import Iterator
from dataclasses import dataclass, field
import os
from pathlib import Path
import shutil
import sqlite3
import struct
import sys
import tempfile
from typing import Any

from ..text import one_line

MCAP_MAGIC = b'\x89MCAP0\r\n'
IDL_SEPARATOR = '=' * 80 + '\n'
SIDECARS = ('-journal', '-wal', '-shm')
"""What sqlite keeps beside a database file; they travel with it."""
MAX_PROBLEMS = 5
"""Problems listed one by one in the report; the rest are counted."""


class RecoveryError(Exception):
    """Nothing can be recovered from a bag, or it cannot be rewritten; the message says why."""


class _Malformed(Exception):
    """A record whose content does not parse."""


@dataclass(frozen=True)
class Topic:
    """A topic as the damaged storage describes it."""

    name: str
    msgtype: str
    serialization_format: str = 'cdr'
    offered_qos_profiles: str = ''
    """As stored (YAML text); '' if none."""
    encoding: str = ''
    """Of the definition: ros2msg, ros2idl, or '' (none stored)."""
    definition: str = ''


@dataclass
class Recovery:
    """What ``recover`` did."""

    bag: Path
    storage: str
    counts: dict[str, int] = field(default_factory=dict)
    """Messages recovered per topic (topics without messages: 0)."""
    problems: list[str] = field(default_factory=list)
    kept: list[tuple[Path, Path]] = field(default_factory=list)
    """(original, where it is now) of each damaged file set aside."""
    nothing_to_do: bool = False

    def report(self) -> str:
        """Return the report printed by ``reindex``."""
        if self.nothing_to_do:
            return (f'{self.bag}: opens as it is (metadata.yaml and a readable {self.storage} '
                    'file); nothing to do (--force rewrites it anyway)')
        lines = [f'{self.bag}: {problem}' for problem in self.problems[:MAX_PROBLEMS]]
        if len(self.problems) > MAX_PROBLEMS:
            lines.append(f'{self.bag}: ... and {len(self.problems) - MAX_PROBLEMS} more problems')
        total = sum(self.counts.values())
        topics = f'{len(self.counts)} topic' + ('' if len(self.counts) == 1 else 's')
        lines.append(f'recovered {total} messages on {topics} into {self.bag} '
                     f'({self.storage}, rosbag2 version 9):')
        width = max((len(name) for name in self.counts), default=0)
        lines += [f'  {name:<{width}}  {count}' for name, count in sorted(self.counts.items())]
        lines += [f'kept the damaged original {old.name} as {new}' for old, new in self.kept]
        return '\n'.join(lines)


# mcap ---------------------------------------------------------------------------------------
def _string(body: memoryview, pos: int) -> tuple[str, int]:
    (size,) = struct.unpack_from('<I', body, pos)
    pos += 4
    if pos + size > len(body):
        raise _Malformed('a string runs past its record')
    return bytes(body[pos:pos + size]).decode(), pos + size


def _decompress(data: bytes, compression: str, size: int) -> bytes:
    """Return a chunk's records, at most ``size`` bytes; raise _Malformed if they are not."""
    if compression == '':
        result = data
    elif compression == 'zstd':
        if sys.version_info >= (3, 14):
            from compression import zstd
        else:
            from backports import zstd
        result = zstd.ZstdDecompressor().decompress(data, max_length=size)
    elif compression == 'lz4':
        from lz4.frame import LZ4FrameDecompressor
        result = LZ4FrameDecompressor().decompress(data, max_length=size)
    else:
        raise _Malformed(f'unknown compression {compression!r}')
    if len(result) != size:
        raise _Malformed(f'{len(result)} bytes of records, the chunk says {size}')
    return result


class McapSource:
    """The readable records of an mcap file, streamed from its start."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.schemas: dict[int, tuple[str, str, str]] = {}
        """id: (type name, encoding, definition)."""
        self.channels: dict[int, Topic] = {}
        self.problems: list[str] = []
        self.unknown_channel = 0
        self.malformed = 0

    @property
    def topics(self) -> list[Topic]:
        """Return the topics seen (with or without messages)."""
        return list(self.channels.values())

    def messages(self) -> Iterator[tuple[Topic, int, bytes]]:
        """Yield (topic, log time ns, CDR data) of each readable message, in file order."""
        name = self.path.name
        size = self.path.stat().st_size
        with self.path.open('rb') as stream:
            if stream.read(8) != MCAP_MAGIC:
                self.problems.append(f'{name}: not an mcap file (no magic at its start)')
                return
            while True:
                start = stream.tell()
                head = stream.read(9)
                if len(head) < 9:
                    self.problems.append(
                        f'{name}: ends at byte {start + len(head)} without its summary and '
                        'footer (truncated: the recorder did not close it)')
                    break
                opcode, length = struct.unpack('<BQ', head)
                if length > size - start - 9:
                    self.problems.append(
                        f'{name}: the record at byte {start} runs past the end of the file '
                        f'({size} bytes): truncated there')
                    break
                if opcode in (0x02, 0x0F):  # footer, data end: the data section is over
                    break
                if opcode in (0x03, 0x04, 0x05, 0x06):
                    body = memoryview(stream.read(length))
                    if opcode == 0x06:
                        yield from self._chunk(body, start)
                    else:
                        message = self._record(opcode, body, start)
                        if message is not None:
                            yield message
                else:
                    stream.seek(length, os.SEEK_CUR)
        if self.unknown_channel:
            self.problems.append(f'{name}: {self.unknown_channel} messages of unknown channels '
                                 'skipped')
        if self.malformed:
            self.problems.append(f'{name}: {self.malformed} malformed records skipped')

    def _chunk(self, body: memoryview, where: int) -> Iterator[tuple[Topic, int, bytes]]:
        name = self.path.name
        try:
            _start, _end, size, crc = struct.unpack_from('<QQQI', body, 0)
            compression, pos = _string(body, 28)
            (length,) = struct.unpack_from('<Q', body, pos)
            pos += 8
            if pos + length > len(body):
                raise _Malformed('its records run past the chunk')
            records = _decompress(bytes(body[pos:pos + length]), compression, size)
            if crc and crc32(records) != crc:
                raise _Malformed('its records fail their CRC')
        except Exception as error:  # noqa: B902 (struct, UnicodeDecodeError, zstd, lz4 errors)
            self.problems.append(f'{name}: the chunk at byte {where} is unreadable '
                                 f'({one_line(error) or type(error).__name__}); skipped')
            return
        inner = memoryview(records)
        pos = 0
        while pos < len(inner):
            if pos + 9 > len(inner):
                self.problems.append(f'{name}: the chunk at byte {where} ends inside a record')
                return
            opcode, length = struct.unpack_from('<BQ', inner, pos)
            if length > len(inner) - pos - 9:
                self.problems.append(f'{name}: a record in the chunk at byte {where} runs past '
                                     "the chunk's end; the rest of the chunk skipped")
                return
            if opcode in (0x03, 0x04, 0x05):
                message = self._record(opcode, inner[pos + 9:pos + 9 + length], where)
                if message is not None:
                    yield message
            pos += 9 + length

    def _record(self, opcode: int, body: memoryview,
                where: int) -> tuple[Topic, int, bytes] | None:
        """Take a schema or a channel; return a message; None for what is not a message."""
        try:
            if opcode == 0x05:
                channel, _sequence, log_time, _publish_time = struct.unpack_from('<HIQQ', body, 0)
                topic = self.channels.get(channel)
                if topic is None:
                    self.unknown_channel += 1
                    return None
                return topic, log_time, bytes(body[22:])
            if opcode == 0x03:
                (schema,) = struct.unpack_from('<H', body, 0)
                type_name, pos = _string(body, 2)
                encoding, pos = _string(body, pos)
                definition, _ = _string(body, pos)
                if schema:
                    self.schemas[schema] = (type_name, encoding, definition)
                return None
            channel, schema = struct.unpack_from('<HH', body, 0)
            topic_name, pos = _string(body, 4)
            message_encoding, pos = _string(body, pos)
            (map_size,) = struct.unpack_from('<I', body, pos)
            pos += 4
            end = pos + map_size
            if end > len(body):
                raise _Malformed('the channel metadata runs past its record')
            metadata = {}
            while pos < end:
                key, pos = _string(body, pos)
                value, pos = _string(body, pos)
                metadata[key] = value
            type_name, encoding, definition = self.schemas.get(schema, ('', '', ''))
            if not type_name:
                raise _Malformed(f'channel {topic_name} has no known schema')
            self.channels[channel] = Topic(
                topic_name, type_name, message_encoding or 'cdr',
                metadata.get('offered_qos_profiles', ''), encoding, definition)
            return None
        except (struct.error, UnicodeDecodeError, _Malformed):
            self.malformed += 1
            return None


# sqlite3 ------------------------------------------------------------------------------------
class Sqlite3Source:
    """The readable rows of an sqlite3 bag file, read from a copy (see the module docstring)."""

    def __init__(self, path: Path, scratch: Path) -> None:
        self.path = path
        self.scratch = scratch
        self.topics: list[Topic] = []
        self.problems: list[str] = []

    def messages(self) -> Iterator[tuple[Topic, int, bytes]]:
        """Yield (topic, timestamp ns, CDR data) of each readable message, in id order."""
        name = self.path.name
        copy = self.scratch / name
        shutil.copyfile(self.path, copy)
        for suffix in SIDECARS[:2]:  # -shm is rebuilt from the -wal
            side = self.path.with_name(name + suffix)
            if side.exists():
                shutil.copyfile(side, copy.with_name(name + suffix))
        _whole_pages(copy)
        connection = sqlite3.connect(copy)
        count = 0
        try:
            cursor = connection.cursor()
            try:
                # A truncated file holds fewer pages than its header says: sqlite calls that
                # corrupt unless the schema is writable (then it reads the pages there are).
                cursor.execute('PRAGMA writable_schema = ON')
                topics = self._topics(cursor)
                rows = cursor.execute('SELECT topic_id, timestamp, data FROM messages ORDER BY id')
            except sqlite3.DatabaseError as error:
                self.problems.append(f'{name}: unreadable ({one_line(error)})')
                return
            skipped = 0
            while True:
                try:
                    row = rows.fetchone()
                except sqlite3.DatabaseError as error:
                    self.problems.append(f'{name}: unreadable after {count} messages '
                                         f'({one_line(error)}); the rest is lost')
                    break
                if row is None:
                    break
                topic_id, stamp, data = row
                topic = topics.get(topic_id)
                if topic is None or not isinstance(stamp, int) or not isinstance(data, bytes):
                    skipped += 1
                    continue
                count += 1
                yield topic, stamp, data
            if skipped:
                self.problems.append(f'{name}: {skipped} malformed messages skipped')
        finally:
            connection.close()

    def _topics(self, cursor: sqlite3.Cursor) -> dict[int, Topic]:
        tables = {row[0] for row in cursor.execute(
            "SELECT name FROM sqlite_master WHERE type = 'table'")}
        for table in ('topics', 'messages'):
            if table not in tables:
                raise sqlite3.DatabaseError(f'no {table} table')
        definitions: dict[str, tuple[str, str]] = {}
        if 'message_definitions' in tables:
            for type_name, encoding, text in cursor.execute(
                    'SELECT topic_type, encoding, encoded_message_definition '
                    'FROM message_definitions ORDER BY id'):
                definitions.setdefault(str(type_name), (str(encoding), str(text)))
        columns = {row[1] for row in cursor.execute('PRAGMA table_info(topics)')}
        qos = 'offered_qos_profiles' if 'offered_qos_profiles' in columns else "''"
        topics = {}
        for topic_id, topic_name, type_name, serialization, offered in cursor.execute(
                f'SELECT id, name, type, serialization_format, {qos} FROM topics ORDER BY id'):
            encoding, text = definitions.get(str(type_name), ('', ''))
            topics[topic_id] = Topic(str(topic_name), str(type_name), str(serialization or 'cdr'),
                                     str(offered or ''), encoding, text)
        self.topics = list(topics.values())
        return topics


def _whole_pages(path: Path) -> None:
    """Cut an sqlite3 file to whole pages: a partial last page reads as rows of zeros."""
    with path.open('rb') as stream:
        header = stream.read(18)
    if len(header) < 18 or not header.startswith(b'SQLite format 3\x00'):
        return
    page = int.from_bytes(header[16:18], 'big')
    page = 65536 if page == 1 else page
    size = path.stat().st_size
    if page >= 512 and size % page:
        os.truncate(path, size - size % page)


# the new bag --------------------------------------------------------------------------------
def definition(topic: Topic) -> tuple[str, str] | None:
    """
    Return (message definition, RIHS01 hash) to write the topic with, or None if unknown.

    The stored definition where it parses (the hash from it, as readers check it), else the
    ROS 2 Jazzy one of the type.
    """
    from rosbags.typesys import get_types_from_idl, get_types_from_msg, get_typestore, Stores
    text = topic.definition
    if text.strip() and topic.encoding in ('ros2msg', 'ros2idl'):
        try:
            types: dict[str, Any] = {}
            if topic.encoding == 'ros2msg':
                types.update(get_types_from_msg(text, topic.msgtype))
            else:
                if not text.startswith(f'{IDL_SEPARATOR}IDL: '):
                    text = f'{IDL_SEPARATOR}IDL: {topic.msgtype}\n{text}'
                for part in text.split(IDL_SEPARATOR)[1:]:
                    types.update(get_types_from_idl(part.split('\n', 1)[1]))
            store = get_typestore(Stores.EMPTY)
            store.register(types)
            return text, store.hash_rihs01(topic.msgtype)
        except Exception:  # noqa: B902 (a damaged definition: the typesys raises many kinds)
            pass
    store = get_typestore(Stores.ROS2_JAZZY)
    if topic.msgtype in store.fielddefs:
        msgdef, _ = store.generate_msgdef(topic.msgtype, ros_version=2)
        return msgdef, store.hash_rihs01(topic.msgtype)
    return None


def _offered(text: str) -> list[Any]:
    from rosbags.rosbag2.metadata import parse_qos
    try:
        return parse_qos(text)
    except Exception:  # noqa: B902 (damaged QoS text: the bag is still worth having)
        return []


def _set_aside(path: Path) -> Path:
    """Rename a damaged file to <name>.damaged (a free name); return the new path."""
    target = path.with_name(path.name + '.damaged')
    number = 1
    while target.exists():
        number += 1
        target = path.with_name(f'{path.name}.damaged{number}')
    path.rename(target)
    return target


def opens(bag: Path) -> bool:
    """Return whether a bag opens as it is (metadata.yaml, readable storage)."""
    if not (bag / 'metadata.yaml').is_file():
        return False
    from rosbags.rosbag2 import Reader
    try:
        with Reader(bag):
            return True
    except Exception:  # noqa: B902 (rosbags raises several kinds for broken bags)
        return False


def storage_files(bag: Path) -> list[Path]:
    """Return the bag's storage files (.mcap or .db3), by name."""
    return sorted(p for p in bag.iterdir() if p.suffix in ('.mcap', '.db3') and p.is_file())


def recover(bag: str | os.PathLike[str], force: bool = False) -> Recovery:
    """
    Recover a bag directory in place (see the module docstring); return what was done.

    Raises
    ------
    RecoveryError
        If there is no such bag directory, no storage file, or nothing readable in it.
    OSError
        If the files cannot be read, written or renamed.

    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    bag = Path(bag)
    if not bag.exists():
        raise RecoveryError(f'{bag}: no such bag')
    if not bag.is_dir():
        raise RecoveryError(f'{bag}: not a bag directory (reindex repairs a directory that holds '
                            'a .mcap or .db3 file)')
    files = storage_files(bag)
    if not files:
        raise RecoveryError(f'{bag}: no .mcap or .db3 file to recover')
    suffixes = {p.suffix for p in files}
    if len(suffixes) > 1:
        raise RecoveryError(f'{bag}: both .mcap and .db3 files; which storage is the bag?')
    storage = 'mcap' if '.mcap' in suffixes else 'sqlite3'
    if not force and opens(bag):
        return Recovery(bag, storage, nothing_to_do=True)
    result = Recovery(bag, storage)
    if not (bag / 'metadata.yaml').exists():
        result.problems.append('no metadata.yaml: the recorder did not close the bag')
    name = bag.resolve().name  # the new storage file is named after the directory, as rosbags does
    scratch = Path(tempfile.mkdtemp(prefix=f'.{name}.reindex-', dir=bag.resolve().parent))
    try:
        copies = scratch / 'copies'
        copies.mkdir()
        out = scratch / name
        writer = Writer(out, version=9, storage_plugin=StoragePlugin.MCAP if storage == 'mcap'
                        else StoragePlugin.SQLITE3)
        writer.open()
        connections: dict[tuple[str, str], Any] = {}
        undefined: set[str] = set()

        def connection(topic: Topic) -> Any:
            key = (topic.name, topic.msgtype)
            if key not in connections and topic.msgtype not in undefined:
                found = definition(topic)
                if found is None:
                    undefined.add(topic.msgtype)
                    result.problems.append(f'no definition of {topic.msgtype} ({topic.name}): '
                                           'its messages are not recovered')
                    return None
                connections[key] = writer.add_connection(
                    topic.name, topic.msgtype, msgdef=found[0], rihs01=found[1],
                    serialization_format=topic.serialization_format,
                    offered_qos_profiles=_offered(topic.offered_qos_profiles))
                result.counts.setdefault(topic.name, 0)
            return connections.get(key)

        try:
            for path in files:
                source = McapSource(path) if storage == 'mcap' else Sqlite3Source(path, copies)
                for topic, stamp, data in source.messages():
                    target = connection(topic)
                    if target is not None:
                        writer.write(target, stamp, data)
                        result.counts[topic.name] += 1
                for topic in source.topics:
                    connection(topic)
                result.problems += source.problems
        except BaseException:
            writer.abort()
            raise
        if not connections:
            writer.abort()
            raise RecoveryError(f'{bag}: nothing readable: '
                                + '; '.join(result.problems or ['no topic in the storage']))
        writer.close()
        for path in files:
            result.kept.append((path, _set_aside(path)))
            aside = result.kept[-1][1]
            for suffix in SIDECARS:
                side = path.with_name(path.name + suffix)
                if side.exists():
                    result.kept.append((side, aside.with_name(aside.name + suffix)))
                    side.rename(result.kept[-1][1])
        if (bag / 'metadata.yaml').exists():
            result.kept.append((bag / 'metadata.yaml', _set_aside(bag / 'metadata.yaml')))
        for item in out.iterdir():
            item.replace(bag / item.name)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return result
