"""
A hand behind the plant node: several joints, simulated together (``rig`` a hand file).

The rig file's joints (``scenario.load_hand``), each a single wire or an antagonistic pair;
``wire_voltages`` (std_msgs/Float64MultiArray, W voltages in the hand's wire order) carries
the split's voltages of every wire at once, and ``joint_states`` the K joints by name. Each
sample period the held voltages go through the safety layer, which judges every wire apart
(a thermal model per wire: the fingers' wires differ), into each joint's rig; each joint's
sensor measures its displacement. The time modes are the one-joint simulation's
(``Realtime``, ``Lockstep``).
"""

from __future__ import annotations

from typing import Any

from .lockstep import Lockstep
from .realtime import Realtime
from .simulation import Simulation
from .state import PlantState
from ..diagnostics import ERROR, OK, WARN
from ...core.model_rate import sample_stamp_ns
from ...plant.hand import Hand, HandSensor
from ...plant.rigs import SingleWire
from ...scenario.disturbances import DisturbanceSchedule


class HandSimulation(Simulation):
    """The simulated hand behind the plant node: every joint stepped in one node."""

    def __init__(self, state: PlantState, lockstep: Lockstep | None, sensor: HandSensor,
                 schedule: DisturbanceSchedule | None) -> None:
        # Not Simulation.__init__: the same runs (prepare, run), the hand's own steps.
        self.state = state
        self.lockstep = lockstep
        hand = state.rig
        assert isinstance(hand, Hand)
        self.hand = hand
        self.sensors = sensor.sensors
        self.schedule = schedule
        self.wire_states = hand.wire_states
        self.currents = [0.0] * hand.channels
        """Each wire's current over the last period, as a current sensor reads it."""
        self._parts = [(rig, part.start, isinstance(rig, SingleWire), [0.0] * rig.channels)
                       for rig, part in zip(hand.rigs, hand.slices)]
        joints = len(hand.joints)
        self.truth: list[float] = [0.0] * joints
        """Each joint's true displacement after the last period, m."""
        self.positions: list[float] = [0.0] * joints
        self.velocities: list[float] = [0.0] * joints
        state.applied = [0.0] * joints  # the signed input of each joint (its effort)
        self.realtime = (None if lockstep is not None
                         else Realtime(state, self.step, self.advance, self.first))

    def step(self) -> float:
        """Apply the held voltages over one period, joint by joint; return 0 (see ``truth``)."""
        state = self.state
        if self.schedule is not None:
            self.schedule.apply(self.hand, state.samples * state.dt)
        safe = state.safety.apply(state.commands.held, state.dt, None, self.currents)
        applied = state.applied
        truth = self.truth
        dt = state.dt
        for k, (rig, start, single, voltages) in enumerate(self._parts):
            for i in range(len(voltages)):
                voltages[i] = safe[start + i]
            truth[k] = rig.apply(voltages, dt)
            applied[k] = voltages[0] if single else voltages[1] - voltages[0]
        wires = self.wire_states
        for i in range(len(wires)):
            self.currents[i] = wires[i].current
        if state.safety.event_count != state.logged_events:
            state.log_safety_events()
        state.samples += 1
        return 0.0

    def publish(self, x: float = 0.0) -> None:
        """Publish the sample of every joint, as each joint's sensor measures it."""
        state = self.state
        if self.realtime is None:
            nanoseconds = sample_stamp_ns(state.samples, state.dt)  # as the offline loop
        else:
            nanoseconds = self.realtime.stamp_ns()
        positions, velocities, truth = self.positions, self.velocities, self.truth
        for k, sensor in enumerate(self.sensors):
            positions[k] = sensor.measure(truth[k])
            velocities[k] = self._parts[k][0].velocity
        state.output.publish_joints(nanoseconds, positions, velocities, state.applied)

    def first(self) -> None:
        """Publish sample 0: every joint at rest."""
        for k, part in enumerate(self._parts):
            self.truth[k] = part[0].displacement
        self.publish()

    def advance(self) -> None:
        """Apply the held voltages over one period and publish the sample that results."""
        self.step()
        self.state.commands.consume()
        self.publish()

    def values(self) -> dict[str, Any]:
        """Return the diagnostic values of the simulated hand (its own state, for comparison)."""
        values: dict[str, Any] = {}
        if self.realtime is not None:
            values['scheduling'] = self.realtime.scheduling
        for name, x in zip(self.hand.joints, self.truth):
            values[f'{name} displacement m'] = x
        for name, wire in zip(self.hand.wires, self.wire_states):
            values[f'{name} temperature degC'] = wire.temperature
        return values


def joint_reports(state: PlantState, hand: Hand) -> dict[str, tuple[Any, str, dict[str, Any]]]:
    """
    Return each joint's status for /diagnostics: its input and its wires' safety.

    ERROR while a trip holds on one of its wires (0 V on that wire: the other joints go on),
    WARN while the hand is disarmed, else OK.
    """
    safety = state.safety
    reports: dict[str, tuple[Any, str, dict[str, Any]]] = {}
    for k, (name, part) in enumerate(zip(hand.joints, hand.slices)):
        values: dict[str, Any] = {'input V': state.applied[k]}
        level, message = OK, 'running'
        for i in range(part.start, part.stop):
            wire = safety.names[i]
            values[f'{wire} estimated temperature degC'] = safety.estimates[i].temperature
            values[f'{wire} energy in window J'] = safety.windows[i].total
            if safety.reasons[i]:
                level, message = ERROR, f'safety trip, 0 V on {wire}: {safety.reasons[i]}'
        if level == OK and not safety.armed:
            level, message = WARN, 'disarmed: 0 V on every wire'
        reports[name] = (level, message, values)
    return reports
