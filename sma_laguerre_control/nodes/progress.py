"""The demo's progress listener: the plant's /diagnostics, in the demo's own process."""

from __future__ import annotations

from collections.abc import Callable, Sequence
import os
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from .qos import DIAGNOSTICS_QOS
from ..contract import DIAGNOSTICS


class PlantReports:
    """
    A node of the demo's own on the graph's domain that takes the nodes' /diagnostics.

    ``on_statuses`` gets each DiagnosticArray's ``status`` list (``cli.demo.plant_report``
    reads the plant's progress from it, without ROS).

    /diagnostics comes once a second of wall time from each node, so this costs the run
    nothing: it never touches the 1 kHz topics (/clock, joint_states). Its own context, no
    signal handlers (Ctrl-C stays the demo's), no rosout, no parameter services.
    """

    def __init__(self, domain_id: int, on_statuses: Callable[[Sequence[Any]], None]) -> None:
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'  # as the graph's nodes
        self._on_statuses = on_statuses
        self._context = Context()
        rclpy.init(context=self._context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self._node = None
        self._executor = None
        try:
            self._node = rclpy.create_node('demo_progress', context=self._context,
                                           enable_rosout=False, start_parameter_services=False)
            self._node.create_subscription(DiagnosticArray, DIAGNOSTICS, self._on_diagnostics,
                                           DIAGNOSTICS_QOS)
            self._executor = SingleThreadedExecutor(context=self._context)
            self._executor.add_node(self._node)
        except BaseException:
            self.close()
            raise

    def _on_diagnostics(self, message: Any) -> None:
        self._on_statuses(message.status)

    def spin(self, timeout: float) -> None:
        """Take the reports that come within ``timeout`` s."""
        assert self._executor is not None  # set in __init__, or it raised
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0.0:
            self._executor.spin_once(timeout_sec=left)

    def close(self) -> None:
        """Leave the graph (idempotent; a failure to is not the demo's: it is ignored)."""
        try:
            if self._executor is not None:
                self._executor.shutdown(timeout_sec=1.0)
            if self._node is not None:
                self._node.destroy_node()
            rclpy.try_shutdown(context=self._context)
        except Exception:  # noqa: B902,S110 (the run is over or going on without it)
            pass
        self._executor = None
        self._node = None
