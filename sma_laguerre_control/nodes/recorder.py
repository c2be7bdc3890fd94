"""
The recorder: writes topics to a rosbag2 bag with rosbags, without rosbag2 or ros2cli.

It subscribes raw (the CDR bytes are what rosbag2 stores, so nothing is deserialised) to each
topic of ``topics`` as soon as the graph shows it, with a QoS compatible with every publisher
(reliable only if all offer reliable, transient local only if all offer it), and stores each
publisher's offered QoS in the bag's metadata, as ``ros2 bag record`` does. Messages are
stamped on receipt: with the system clock, or with ``use_sim_time`` the latest /clock
received (as ``ros2 bag record --use-sim-time``). The bag is closed, complete and readable,
on SIGINT and SIGTERM.

*Decision*: with ``use_sim_time`` the recorder reads /clock itself, raw (the stamp from the
CDR bytes, as the progress below), and takes rclpy's TimeSource subscription away: that one
deserialises each /clock message, makes a Time and sets the node clock's override, and each
message written would ask the clock for a Time again: work at every sample of a lockstep run.
The node's clock (the stamps of its /diagnostics) is set from the latest /clock every 0.1 s of
wall time. ``use_sim_time`` is read at the start only: a change while recording is refused
with the reason (the bag would mix two clocks).

``storage``: mcap (default) or sqlite3; the format is rosbag2 version 9 (Jazzy).

History: each subscription keeps the last ``HISTORY_DEPTH`` (2000) messages, so a recorder
that falls up to 2000 messages behind on a topic loses nothing: a lockstep plant waits on
``~/progress`` (below) once the recorder is its ``recorder_window`` samples behind, and a
window of up to 500 samples still leaves a fourfold margin. Not KEEP_ALL:
a DDS reader keeps "all" only up to its resource limits and then stops acknowledging, which
against the publishers' keep-last writers loses messages just the same; a bound keeps the
memory of a recorder that cannot keep up (realtime mode on an overloaded machine) bounded, and
what it loses shows in the bag as missing stamps.

Crash safety: every ``CHUNK_PERIOD`` (0.1 s of wall time) the mcap chunk in progress is
closed and written to the file (rosbags keeps a chunk in memory until it holds 1 MiB, several
seconds at 1 kHz), and every ``FLUSH_PERIOD`` (1 s) the file is fsynced, on a thread of its
own (``Syncer``) so that no callback of the process waits for the disk; the sqlite3
transaction is committed every ``FLUSH_PERIOD`` (rosbags commits only at close). After
SIGKILL or a power loss, the bag has no metadata.yaml (rosbags writes it at close) and an
mcap file has no summary; ``reindex BAG`` recovers everything up to about the last 0.1 s
(SIGKILL) or 1 s (a power loss).

Progress: ``~/progress`` (std_msgs/Header; reliable, keep last 10, volatile) carries the
header stamp of the latest measurement (``joint_states`` in the node's namespace, if recorded)
written to the bag, read from the raw CDR (the encapsulation header, then the stamp's int32 sec
and uint32 nanosec) without deserialising; published at every 20th measurement written and on
a 0.1 s wall timer, once there is one. A lockstep plant waits on it, so that the recorder
never falls far behind (backpressure).
"""

from __future__ import annotations

from collections.abc import Callable
from datetime import datetime
from functools import partial
import importlib
import os
from pathlib import Path
import sys
import threading
from time import time_ns
from typing import Any, cast

from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import ROSClock
from rclpy.clock_type import ClockType
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from rosbags.interfaces import (
    Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from rosgraph_msgs.msg import Clock as ClockMessage
from std_msgs.msg import Header

from .diagnostics import Diagnostics, OK, WARN
from .parameters import ConfigurationError, ParameterizedNode
from .process import main_for, wall_timer
from .schema import JOINTS, Param
from ..contract import (
    CLOCK, header_stamp, MEASUREMENT, nanoseconds, PROGRESS, RECORDED, RECORDED_JOINTS,
    RECORDED_JOINTS_OPTIONAL, RECORDED_OPTIONAL)

DEFAULT_TOPICS = list(RECORDED)
PARAMS = (
    Param('topics', DEFAULT_TOPICS, 'topics to record (relative names: in the namespace); the '
          'default with joints set: the topics of several joints', read_only=True),
    Param('output', '', 'bag directory to create; empty: runs/bag_<date>_<time>', read_only=True),
    Param('storage', 'mcap', 'mcap or sqlite3', choices=('mcap', 'sqlite3'), read_only=True),
    JOINTS,
)
HISTORY_DEPTH = 2000
"""Messages each subscription keeps while the recorder is behind (see the module docstring)."""
FLUSH_PERIOD = 1.0
"""Wall time between two flushes of the bag to the disk, s: what a power loss can lose."""
CHUNK_PERIOD = 0.1
"""
Wall time between two writes of the bag's mcap chunk to its file, s: what SIGKILL can lose.

Closing a chunk costs rosbags time per message (its message index is written one integer at
a time), so a chunk of a whole second would hold a composed realtime plant's tick once a
second; a chunk every 0.1 s is a tenth of that work at a time.
"""
CHUNKS_PER_SYNC = round(FLUSH_PERIOD / CHUNK_PERIOD)
"""Chunk writes per fsync."""
CLOCK_READER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                              reliability=ReliabilityPolicy.BEST_EFFORT)
"""The recorder's /clock subscription: rclpy's TimeSource's own QoS (any publisher matches)."""
PROGRESS_EVERY = 20
DISCOVERY_QUIET = 50
DISCOVERY_SLOWDOWN = 10
"""
Once only optional topics are missing and none was found for 50 discoveries (5 s), the graph
is looked at every 10th time (1 s).
"""
"""Measurements written between two progress messages (besides the 0.1 s timer)."""
PROGRESS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)


def _time(duration: Any) -> QosTime:
    nanoseconds = duration.nanoseconds
    return QosTime(sec=nanoseconds // 1_000_000_000, nsec=nanoseconds % 1_000_000_000)


def offered_qos(profile: QoSProfile) -> Qos:
    """Convert an rclpy QoS profile to the rosbags form stored in a bag's metadata."""
    return Qos(
        history=QosHistory(int(profile.history)), depth=profile.depth,
        reliability=QosReliability(int(profile.reliability)),
        durability=QosDurability(int(profile.durability)), deadline=_time(profile.deadline),
        lifespan=_time(profile.lifespan), liveliness=QosLiveliness(int(profile.liveliness)),
        liveliness_lease_duration=_time(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions)


def flush_storage(writer: Writer, sync: Callable[[int], None] | None = os.fsync) -> None:
    """
    Make what has been written to the bag reach its file (and, with ``sync``, the disk).

    ``sync`` makes the mcap file's descriptor durable: ``os.fsync`` here and now, a
    ``Syncer``'s ``request`` to do it on a thread of its own, or None: the chunk only reaches
    the file (the operating system has it, a killed process loses none of it; a power loss
    may). An sqlite3 bag commits only with a ``sync`` (sqlite syncs the disk at each commit).

    rosbags 0.11.9 has no public flush: its mcap storage keeps the current chunk in memory
    until it holds 1 MiB, and its sqlite3 storage commits at close only. This is the one place
    that reaches into rosbags' storage objects (``Writer.storage``; McapWriter's ``chunk``,
    ``close_chunk()`` and ``bio``; Sqlite3Writer's ``conn``); test_recovery.py fails loudly
    (AttributeError or a bag that lost its messages) if a rosbags release changes them.
    """
    from rosbags.rosbag2.storage_mcap import McapWriter
    from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
    storage = writer.storage
    if isinstance(storage, McapWriter):
        if storage.chunk.msgs:  # a chunk without messages (schemas, channels) waits for one
            storage.close_chunk()
        storage.bio.flush()
        if sync is not None:
            sync(storage.bio.fileno())
    elif isinstance(storage, Sqlite3Writer):
        if sync is not None:
            storage.conn.commit()  # synchronous=FULL (sqlite's default): durable when it returns
    else:
        raise TypeError(f'cannot flush a {type(storage).__name__} storage')


class Syncer:
    """
    fsync a file on a thread of its own, so that the executor's thread never waits for a disk.

    An fsync of the bag takes milliseconds (the mcap chunks of the last second): on the
    executor's thread it would hold every callback of the process, and a composed realtime
    plant's 1 kHz tick would come late once a second. ``request(fd)`` returns at once; the
    thread syncs the descriptor (a request made while one is under way is merged with the
    next). ``stop()`` waits for the sync under way and ends the thread: call it before the
    file is closed.
    """

    def __init__(self) -> None:
        self._wanted: int | None = None
        self._stopping = False
        self._condition = threading.Condition()
        self.error: OSError | None = None
        """The last fsync's failure (a full or lost disk), for the node to report."""
        self._thread = threading.Thread(target=self._run, name='bag-fsync', daemon=True)
        self._thread.start()

    def request(self, descriptor: int) -> None:
        """Ask for ``descriptor`` to be synced; return at once."""
        with self._condition:
            self._wanted = descriptor
            self._condition.notify()

    def stop(self) -> None:
        """Finish the sync under way (and one asked for), then end the thread."""
        with self._condition:
            self._stopping = True
            self._condition.notify()
        self._thread.join()

    def _run(self) -> None:
        while True:
            with self._condition:
                while self._wanted is None and not self._stopping:
                    self._condition.wait()
                descriptor, self._wanted = self._wanted, None
                if descriptor is None:
                    return
            try:
                os.fsync(descriptor)
                self.error = None
            except OSError as error:
                self.error = error


def message_class(type_name: str) -> type:
    """Return the Python class of a type like 'std_msgs/msg/Float64'."""
    package, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


class RecorderNode(ParameterizedNode):
    """Record topics to a bag (see the module docstring)."""

    PARAMS = PARAMS

    def __init__(self) -> None:
        super().__init__('recorder', PARAMS)
        v = self.values
        path = Path(v['output'] or Path('runs') / datetime.now().strftime('bag_%Y%m%d_%H%M%S'))
        if path.exists():
            raise ConfigurationError(f'bag directory {path} exists already; not overwriting')
        path.parent.mkdir(parents=True, exist_ok=True)
        plugin = StoragePlugin.MCAP if v['storage'] == 'mcap' else StoragePlugin.SQLITE3
        self.path = path
        self._writer = Writer(path, version=9, storage_plugin=plugin)
        self._writer.open()
        _sync_directory(path)
        self._syncer = Syncer()
        self._typestore = get_typestore(Stores.ROS2_JAZZY)
        topics, optional = list(v['topics']), frozenset[str]()
        if topics == DEFAULT_TOPICS:  # the default: one joint's topics, or several joints'
            topics, optional = ((list(RECORDED_JOINTS), RECORDED_JOINTS_OPTIONAL) if v['joints']
                                else (topics, RECORDED_OPTIONAL))
        self._wanted = {self.resolve_topic_name(t): t for t in topics}
        self._optional = optional
        self._connections: dict[str, Any] = {}
        self._raw_subscriptions: list[Any] = []
        self.counts: dict[str, int] = {}
        self._unknown: set[str] = set()
        self._closed = False
        self._draining = False
        self.drained = 0
        """Messages written at the stop by ``drain``, after the executor (their stamps late)."""
        measurement = self.resolve_topic_name(MEASUREMENT)
        self._measurement = measurement if measurement in self._wanted else None
        self._measurements = 0
        self._progress = Header()
        self._progressing = False
        self._progress_publisher = self.create_publisher(Header, PROGRESS, PROGRESS_QOS)
        wall_timer(self, 0.1, self._publish_progress)
        self._chunks = 0
        wall_timer(self, CHUNK_PERIOD, self._flush)
        # Discovery runs on wall time: with use_sim_time, simulated time only starts once the
        # plant runs, and a lockstep plant may wait for this recorder to subscribe.
        self._quiet = 0
        """Discoveries since a topic was last found."""
        wall_timer(self, 0.1, self._discover)
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        self._clock_ns = 0
        """With use_sim_time: the latest /clock received, ns (0 before the first one)."""
        self._clock_subscriptions: list[Any] = []
        if self._sim_time:
            self._time_source.detach_node()  # rclpy's /clock subscription (see the docstring)
            self._clock_subscriptions.append(self.create_subscription(
                ClockMessage, CLOCK, self._on_clock, CLOCK_READER_QOS, raw=True))
        self.add_on_set_parameters_callback(self._refuse_clock_change)
        Diagnostics(self, self._report)
        self.get_logger().info(f'recording to {path} ({v["storage"]}; stamps on receipt from '
                               f'{"/clock" if self._sim_time else "the system clock"})')

    def _discover(self) -> None:
        """
        Subscribe to wanted topics that have appeared in the graph.

        Every 0.1 s while a topic that is not optional is missing, and for 5 s after the
        last topic found; then once a second (a graph without the optional topics, rig A's,
        asked the graph for every topic 10 times a second for the whole run: 1.7 % of a
        composed lockstep run).
        """
        if len(self._connections) == len(self._wanted):
            return
        self._quiet += 1
        if self._quiet > DISCOVERY_QUIET and self._quiet % DISCOVERY_SLOWDOWN and all(
                self._wanted[t] in self._optional for t in self._wanted
                if t not in self._connections):
            return
        for topic, types in self.get_topic_names_and_types():
            if topic not in self._wanted or topic in self._connections:
                continue
            type_name = types[0]
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue
            try:
                cls = message_class(type_name)
                connection = self._writer.add_connection(
                    topic, type_name, typestore=self._typestore,
                    offered_qos_profiles=[offered_qos(p.qos_profile) for p in publishers])
            except (ImportError, AttributeError, KeyError, ValueError) as error:
                if topic not in self._unknown:
                    self._unknown.add(topic)
                    self.get_logger().error(f'cannot record {topic} ({type_name}): {error}')
                continue
            reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE
                           for p in publishers)
            latched = all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                          for p in publishers)
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST, depth=HISTORY_DEPTH,
                reliability=ReliabilityPolicy.RELIABLE if reliable
                else ReliabilityPolicy.BEST_EFFORT,
                durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                else DurabilityPolicy.VOLATILE)
            self._connections[topic] = connection
            self._quiet = 0
            self.counts[topic] = 0
            self._raw_subscriptions.append(self.create_subscription(
                cls, topic, partial(self._write, topic, connection), qos, raw=True))

    def _write(self, topic: str, connection: Any, data: bytes) -> None:
        if self._closed:
            return
        self._writer.write(connection, self._clock_ns if self._sim_time else time_ns(), data)
        self.counts[topic] += 1
        if topic == self._measurement:
            stamp = header_stamp(data)
            if stamp is not None:
                self._progress.stamp.sec, self._progress.stamp.nanosec = stamp
                self._progressing = True
                self._measurements += 1
                if self._measurements % PROGRESS_EVERY == 0 and not self._draining:
                    self._progress_publisher.publish(self._progress)

    def _on_clock(self, data: bytes) -> None:
        stamp = header_stamp(data)  # rosgraph_msgs/Clock: the Time is its first field
        if stamp is not None:
            self._clock_ns = nanoseconds(*stamp)

    def _refuse_clock_change(self, parameters: list[Any]) -> SetParametersResult:
        for parameter in parameters:
            if parameter.name == 'use_sim_time' and bool(parameter.value) != self._sim_time:
                return SetParametersResult(
                    successful=False, reason='use_sim_time: the recorder reads it at the start '
                    'only (a bag stamped with two clocks could not be analysed); restart it')
        return SetParametersResult(successful=True)

    def _publish_progress(self) -> None:
        if self._sim_time:  # the node's clock, for its /diagnostics stamps
            cast(ROSClock, self.get_clock()).set_ros_time_override(
                Time(nanoseconds=self._clock_ns, clock_type=ClockType.ROS_TIME))
        if self._progressing and not self._closed:
            self._progress_publisher.publish(self._progress)

    def _flush(self) -> None:
        if self._closed:
            return
        try:
            self._chunks += 1
            durable = self._chunks % CHUNKS_PER_SYNC == 0
            flush_storage(self._writer, self._syncer.request if durable else None)
            if self._syncer.error is not None:
                raise self._syncer.error
        except OSError as error:  # a full disk: say so, and keep recording what fits
            self.get_logger().error(f'cannot flush {self.path}: {error}',
                                    throttle_duration_sec=10.0)

    def drain(self) -> int:
        """
        Write what the subscriptions' middleware holds and no callback has taken; return how many.

        At the stop, messages that reached this recorder but waited for the executor would be
        lost with it: a lockstep run's last answers, or a backlog of a recorder behind. The
        /clock of the stamps first. At most ``HISTORY_DEPTH`` messages per subscription (what
        its history can hold), so that publishers still running cannot keep it here. Their
        stamps are those of the drain (the latest /clock, or the system clock): right for the
        last answers of a lockstep run, which ends only once this recorder has written its
        last sample; late for a backlog of a realtime recorder behind (``drained`` counts
        them). No progress is published meanwhile.
        """
        before = sum(self.counts.values())
        self._draining = True
        for subscription in [*self._clock_subscriptions, *self._raw_subscriptions]:
            for _ in range(HISTORY_DEPTH):
                try:
                    with subscription.handle:
                        taken = subscription.handle.take_message(subscription.msg_type, True)
                except Exception:  # noqa: B902 (InvalidHandle, RCLError: nothing to take)
                    break
                if taken is None:
                    break
                subscription.callback(taken[0])
        written = sum(self.counts.values()) - before
        self.drained += written
        return written

    def close(self) -> None:
        """Take what is left (``drain``), close the bag (metadata, mcap summary); idempotent."""
        if self._closed:
            return
        try:
            self.drain()
        except Exception as error:  # noqa: B902 (a full disk, a context gone: close anyway)
            print(f'[recorder] could not take what was left: {error}', flush=True)
        finally:
            self._closed = True
            self._syncer.stop()  # no fsync of a descriptor that close() frees
            self._writer.close()
            total = sum(self.counts.values())
            # print, not the logger: after SIGINT the context (and /rosout) is already down
            print(f'[recorder] closed {self.path}: {total} messages ({self.drained} taken at '
                  'the stop)', flush=True)

    def destroy_node(self) -> None:
        """Close the bag, then destroy the node."""
        self.close()
        super().destroy_node()

    def _report(self):
        missing = sorted(self._wanted[t] for t in self._wanted if t not in self._connections)
        values = {f'messages {topic}': count for topic, count in self.counts.items()}
        values['bag'] = str(self.path)
        if self._progressing:
            values['last measurement stamp s'] = (self._progress.stamp.sec
                                                  + self._progress.stamp.nanosec * 1e-9)
        if missing:
            values['not seen yet'] = ', '.join(missing)
            if any(topic not in self._optional for topic in missing):
                return WARN, f'recording; not seen yet: {", ".join(missing)}', values
        return OK, 'recording', values


def _sync_directory(path: Path) -> None:
    """Make a new directory entry (the bag's file) survive a power loss (POSIX)."""
    if hasattr(os, 'O_DIRECTORY'):
        descriptor = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
        try:
            os.fsync(descriptor)
        finally:
            os.close(descriptor)


def main(args: list[str] | None = None) -> int:
    """Run the recorder node."""
    return main_for(RecorderNode, args)


if __name__ == '__main__':
    sys.exit(main())
