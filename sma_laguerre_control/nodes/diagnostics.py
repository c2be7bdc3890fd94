"""The /diagnostics of every node: one status per node, published once a second."""

from __future__ import annotations

from collections.abc import Callable
from time import monotonic
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from .process import wall_timer
from .qos import DIAGNOSTICS_QOS
from ..contract import DIAGNOSTICS


OK = DiagnosticStatus.OK


WARN = DiagnosticStatus.WARN


ERROR = DiagnosticStatus.ERROR


Report = tuple[Any, str, dict[str, Any]]
"""What a node reports: (level, message, {key: value})."""


class Diagnostics:
    """
    Publish a node's DiagnosticStatus on /diagnostics at 1 Hz of wall time.

    ``report`` returns (level, message, {key: value}); values are formatted here, once a
    second, never in the 1 kHz paths. ``joints`` (a node of several joints) returns a report
    per joint, {joint: report}, published in the same array as statuses named
    ``<node>: <joint>`` beside the node's own, so that a fault of one joint shows as that
    joint's.
    """

    def __init__(self, node: Node, report: Callable[[], Report], period: float = 1.0,
                 joints: Callable[[], dict[str, Report]] | None = None) -> None:
        self._node = node
        self._report = report
        self._joints = joints
        self._name = f'{node.get_name()}'
        self._hardware = node.get_fully_qualified_name()
        self._publisher = node.create_publisher(DiagnosticArray, DIAGNOSTICS, DIAGNOSTICS_QOS)
        self._period = period
        self._timer = wall_timer(node, period, self.publish)
        self._due: float | None = None  # ``publish_from_loop``: when the next is due

    def publish_from_loop(self) -> None:
        """
        Publish from the caller's loop from now on, not from the timer (``publish_if_due``).

        A realtime plant calls ``publish_if_due`` right after a tick, when the period has the
        most time left: a hand's statuses take about a millisecond to make and send, which
        the timer, firing at any moment, would put in front of the next tick (a late tick a
        second).
        """
        self._node.destroy_timer(self._timer)
        self._due = monotonic()

    def publish_if_due(self, now: float) -> None:
        """Publish if a period has passed since the last (``publish_from_loop``)."""
        if self._due is not None and now >= self._due:
            self._due = now + self._period
            self.publish()

    def _status(self, name: str, report: Report) -> DiagnosticStatus:
        level, message, values = report
        status = DiagnosticStatus(level=level, name=name, message=message,
                                  hardware_id=self._hardware)
        status.values = [KeyValue(key=k, value=_format(v)) for k, v in values.items()]
        return status

    def publish(self) -> None:
        """Publish the node's status now (and its joints')."""
        statuses = [self._status(self._name, self._report())]
        if self._joints is not None:
            statuses += [self._status(f'{self._name}: {joint}', report)
                         for joint, report in self._joints().items()]
        array = DiagnosticArray(status=statuses)
        array.header.stamp = self._node.get_clock().now().to_msg()
        self._publisher.publish(array)


def _format(value: Any) -> str:
    if isinstance(value, float):
        return f'{value:.6g}'
    return str(value)
