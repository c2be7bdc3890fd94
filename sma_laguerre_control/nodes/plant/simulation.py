"""
The simulation backend: the rig of the rig file, its sensor and disturbances, in either mode.

Each sample period the held commands go through the safety layer into the rig (zero-order
hold), and the rig's current is kept for the next temperature estimate, as a board's current
sensor reads it. The time mode decides when: ``Realtime`` on the wall clock, ``Lockstep``
once each sample has been answered.
"""

from __future__ import annotations

from typing import Any

from .lockstep import Lockstep
from .realtime import Realtime
from .state import PlantState
from ..process import realtime_scheduling
from ...core.model_rate import sample_stamp_ns
from ...plant.hand import Hand
from ...plant.sensor import Sensor
from ...scenario.disturbances import DisturbanceSchedule


class Simulation:
    """The simulated rig behind the plant node (``backend: simulation``)."""

    events = True
    """Runs on the EventsExecutor (``process.executor_for``)."""

    def __init__(self, state: PlantState, lockstep: Lockstep | None, sensor: Sensor,
                 schedule: DisturbanceSchedule | None) -> None:
        self.state = state
        self.lockstep = lockstep
        rig = state.rig
        assert not isinstance(rig, Hand)  # a hand is HandSimulation's
        self.rig = rig
        self.sensor = sensor
        self.schedule = schedule
        self.wires = [getattr(self.rig, name) for name in state.wiring.wires]
        self.currents = [0.0] * self.rig.channels
        """Each wire's current over the last period, as a current sensor reads it."""
        self.realtime = (None if lockstep is not None
                         else Realtime(state, self.step, self.advance, self.first))

    def prepare(self) -> None:
        """Realtime: put this thread under SCHED_FIFO before the executor is made (inherited)."""
        if self.realtime is None:
            return
        node = self.state.node
        scheduling, refused = realtime_scheduling(node.values['realtime_priority'])
        self.realtime.scheduling = scheduling
        if refused:
            node.get_logger().warning(f'realtime: {refused}; the ticks may come late on a busy '
                                      'computer')

    def run(self, executor: Any) -> None:
        """Run in the node's time mode until its duration or a stop."""
        if self.lockstep is None:
            assert self.realtime is not None  # one of the two modes, made in __init__
            self.realtime.run(executor)
        elif self.lockstep.wait_for_start(executor):
            self.lockstep.run(executor, self.first, self.advance)

    def step(self) -> float:
        """Apply the held commands over one period; return the true displacement."""
        state = self.state
        if self.schedule is not None:
            self.schedule.apply(self.rig, state.samples * state.dt)
        safe = state.safety.apply(state.commands.held, state.dt, None, self.currents)
        x = self.rig.apply(safe, state.dt)
        wires = self.wires
        for i in range(len(wires)):
            self.currents[i] = wires[i].current
        if state.safety.event_count != state.logged_events:
            state.log_safety_events()
        state.applied = state.wiring.signed(safe)
        state.samples += 1
        return x

    def publish(self, x: float) -> None:
        """Publish the sample of true displacement ``x``, as the sensor measures it."""
        state = self.state
        if self.realtime is None:
            nanoseconds = sample_stamp_ns(state.samples, state.dt)  # as the offline loop
        else:  # on the grid of sample periods from the start, in wall-clock time
            nanoseconds = self.realtime.stamp_ns()
        state.output.publish(nanoseconds, self.sensor.measure(x), self.rig.velocity,
                             state.applied, state.applied, self.currents[0])

    def first(self) -> None:
        """Publish sample 0: the rig at rest."""
        self.publish(self.rig.displacement)

    def advance(self) -> None:
        """Apply the held commands over one period and publish the sample that results."""
        x = self.step()
        self.state.commands.consume()
        self.publish(x)

    def status(self, level: Any, message: str) -> tuple[Any, str]:
        """Return the backend's status: a simulated rig adds none."""
        return level, message

    def values(self) -> dict[str, Any]:
        """Return the diagnostic values of the simulated rig (its own state, for comparison)."""
        values: dict[str, Any] = {'displacement m': self.rig.displacement}
        if self.realtime is not None:
            values['scheduling'] = self.realtime.scheduling
        for key, value in self.state.wiring.values:
            values[key] = value(self.rig)
        return values
