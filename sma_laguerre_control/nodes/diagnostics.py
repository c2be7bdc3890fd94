"""The /diagnostics of every node: one status per node, published once a second."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from .process import wall_timer
from .qos import DIAGNOSTICS_QOS
from ..contract import DIAGNOSTICS


OK = DiagnosticStatus.OK


WARN = DiagnosticStatus.WARN


ERROR = DiagnosticStatus.ERROR


class Diagnostics:
    """
    Publish one DiagnosticStatus of a node on /diagnostics at 1 Hz of wall time.

    ``report`` returns (level, message, {key: value}); values are formatted here, once a
    second, never in the 1 kHz paths.
    """

    def __init__(self, node: Node, report: Callable[[], tuple[bytes, str, dict[str, Any]]],
                 period: float = 1.0) -> None:
        self._node = node
        self._report = report
        self._name = f'{node.get_name()}'
        self._hardware = node.get_fully_qualified_name()
        self._publisher = node.create_publisher(DiagnosticArray, DIAGNOSTICS, DIAGNOSTICS_QOS)
        self._timer = wall_timer(node, period, self.publish)

    def publish(self) -> None:
        """Publish the node's status now."""
        level, message, values = self._report()
        status = DiagnosticStatus(level=level, name=self._name, message=message,
                                  hardware_id=self._hardware)
        status.values = [KeyValue(key=k, value=_format(v)) for k, v in values.items()]
        array = DiagnosticArray(status=[status])
        array.header.stamp = self._node.get_clock().now().to_msg()
        self._publisher.publish(array)


def _format(value: Any) -> str:
    if isinstance(value, float):
        return f'{value:.6g}'
    return str(value)
