"""
What the plant node's parts share: the run's state and counters, and the backend interface.

The node (``node``) makes one ``PlantState`` and hands it to its time mode and its backend;
they read and advance it, and none of them imports the node's module: the data go one way,
from the node to its parts.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from .commands import Commands
from .output import SampleOutput
from .wiring import Wiring
from ..parameters import ParameterizedNode
from ...plant.hand import Hand
from ...plant.rigs import AntagonisticPair, SingleWire
from ...safety import SafetyLayer


@dataclass
class Counts:
    """What the time modes count, for /diagnostics (0 where a mode does not count it)."""

    late: int = 0
    """Realtime: ticks that found more than one period elapsed."""
    missed: int = 0
    """Realtime: periods integrated without a sample published."""
    max_period: float = 0.0
    """Realtime: the longest wall time between two ticks, s."""
    lockstep_timeouts: int = 0
    """Lockstep: samples left unanswered for ``lockstep_timeout`` (and published again)."""
    recorder_waits: int = 0
    """Lockstep: waits of ``lockstep_timeout`` for a recorder behind."""


class Backend(Protocol):
    """Where the samples come from: the simulated rig (``simulation``) or a board (``serial``)."""

    events: bool
    """Whether it runs on the EventsExecutor (else the SingleThreadedExecutor)."""

    def prepare(self) -> None:
        """Do what must come before the executor is made (its threads inherit it)."""

    def run(self, executor: Any) -> None:
        """Publish samples and apply the commands until the duration or a stop."""

    def status(self, level: Any, message: str) -> tuple[Any, str]:
        """Return its status if worse than ``level``, else ``level, message``."""

    def values(self) -> dict[str, Any]:
        """Return its diagnostic values."""


class PlantState:
    """The state of a plant's run, shared by the node, its time mode and its backend."""

    def __init__(self, node: ParameterizedNode, rig: SingleWire | AntagonisticPair | Hand,
                 wiring: Wiring, safety: SafetyLayer, commands: Commands,
                 output: SampleOutput) -> None:
        self.node = node
        """The ROS node: its parameters, logger, clock and the graph."""
        self.rig = rig
        self.wiring = wiring
        self.safety = safety
        self.commands = commands
        self.output = output
        values = node.values
        self.dt = 1.0 / values['sample_rate']
        self.duration = values['duration']
        self.command_timeout = values['command_timeout']
        """Read per sample, so kept here (changeable: the node sets it)."""
        self.samples = 0
        """Samples so far (the index of the current one)."""
        self.applied: Any = 0.0
        """The signed input applied over the last period, V (joint_states' effort); for a hand,
        a list of one per joint."""
        self.started = 0.0
        """When the run started (``time.monotonic``), 0 before; for the achieved rate."""
        self.counts = Counts()
        self.on_answer: Callable[[], None] | None = None
        """Set while a lockstep simulation runs: called when a command or the progress comes."""
        self.logged_events = 0
        """The safety layer's ``event_count`` when its events were last logged."""

    def at_end(self) -> bool:
        """Return whether the current sample is the last of the run (its ``duration``)."""
        return bool(self.duration) and self.samples * self.dt >= self.duration

    def log_safety_events(self) -> None:
        """
        Log each trip, and each end of one, once (not per sample).

        The callers call it only when ``safety.event_count`` differs from ``logged_events``.
        """
        safety = self.safety
        new = min(safety.event_count - self.logged_events, len(safety.events))
        self.logged_events = safety.event_count
        log = self.node.get_logger()
        for event in list(safety.events)[len(safety.events) - new:]:
            if event.tripped:
                log.error(f'safety trip at t = {event.time:.3f} s: {event.reason}')
            else:
                log.info(f'safety at t = {event.time:.3f} s: {event.reason}')
