"""
The recorder: writes topics to a rosbag2 bag with rosbags, without rosbag2 or ros2cli.

It subscribes raw (the CDR bytes are what rosbag2 stores, so nothing is deserialised) to each
topic of ``topics`` as soon as the graph shows it, with a QoS compatible with every publisher
(reliable only if all offer reliable, transient local only if all offer it), and stores each
publisher's offered QoS in the bag's metadata, as ``ros2 bag record`` does. Messages are
stamped with the node's clock on receipt (simulated time with ``use_sim_time``). The bag is
closed, complete and readable, on SIGINT and SIGTERM. ``storage``: mcap (default) or sqlite3;
the format is rosbag2 version 9 (Jazzy).
"""

from __future__ import annotations

from datetime import datetime
import importlib
from pathlib import Path
import sys
from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import (
    Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

from .common import (
    ConfigurationError, Diagnostics, main_for, OK, Param, ParameterizedNode, wall_timer, WARN)

DEFAULT_TOPICS = ['reference', 'reference_stamped', 'joint_states', 'voltage_command',
                  'laguerre_weights', 'voltage_left', 'voltage_right', '/diagnostics']
OPTIONAL_TOPICS = frozenset({'reference_stamped', 'voltage_left', 'voltage_right'})
"""Default topics that only some graphs have (lockstep; rig B): their absence is no warning."""
PARAMS = (
    Param('topics', DEFAULT_TOPICS, 'topics to record (relative names: in the namespace)',
          read_only=True),
    Param('output', '', 'bag directory to create; empty: runs/bag_<date>_<time>', read_only=True),
    Param('storage', 'mcap', 'mcap or sqlite3', choices=('mcap', 'sqlite3'), read_only=True),
)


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
        self._typestore = get_typestore(Stores.ROS2_JAZZY)
        self._wanted = {self.resolve_topic_name(t): t for t in v['topics']}
        self._optional = OPTIONAL_TOPICS if list(v['topics']) == DEFAULT_TOPICS else frozenset()
        self._connections: dict[str, Any] = {}
        self._raw_subscriptions: list[Any] = []
        self.counts: dict[str, int] = {}
        self._unknown: set[str] = set()
        self._closed = False
        # Discovery runs on wall time: with use_sim_time, simulated time only starts once the
        # plant runs, and a lockstep plant may wait for this recorder to subscribe.
        wall_timer(self, 0.1, self._discover)
        Diagnostics(self, self._report)
        self.get_logger().info(f'recording to {path} ({v["storage"]})')

    def _discover(self) -> None:
        """Subscribe to wanted topics that have appeared in the graph."""
        if len(self._connections) == len(self._wanted):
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
                history=HistoryPolicy.KEEP_LAST, depth=1000,
                reliability=ReliabilityPolicy.RELIABLE if reliable
                else ReliabilityPolicy.BEST_EFFORT,
                durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                else DurabilityPolicy.VOLATILE)
            self._connections[topic] = connection
            self.counts[topic] = 0
            self._raw_subscriptions.append(self.create_subscription(
                cls, topic, lambda data, topic=topic, connection=connection:
                self._write(topic, connection, data), qos, raw=True))

    def _write(self, topic: str, connection: Any, data: bytes) -> None:
        if self._closed:
            return
        self._writer.write(connection, self.get_clock().now().nanoseconds, data)
        self.counts[topic] += 1

    def close(self) -> None:
        """Close the bag (writes the metadata and the mcap summary); idempotent."""
        if not self._closed:
            self._closed = True
            self._writer.close()
            total = sum(self.counts.values())
            # print, not the logger: after SIGINT the context (and /rosout) is already down
            print(f'[recorder] closed {self.path}: {total} messages', flush=True)

    def destroy_node(self) -> None:
        """Close the bag, then destroy the node."""
        self.close()
        super().destroy_node()

    def _report(self):
        missing = sorted(self._wanted[t] for t in self._wanted if t not in self._connections)
        values = {f'messages {topic}': count for topic, count in self.counts.items()}
        values['bag'] = str(self.path)
        if missing:
            values['not seen yet'] = ', '.join(missing)
            if any(topic not in self._optional for topic in missing):
                return WARN, f'recording; not seen yet: {", ".join(missing)}', values
        return OK, 'recording', values


def main(args: list[str] | None = None) -> int:
    """Run the recorder node."""
    return main_for(RecorderNode, args)


if __name__ == '__main__':
    sys.exit(main())
