"""
Realtime: the simulated wire follows the wall clock, as a real one does.

The plant's loop ticks at the sample rate; at each tick the rig integrates over the whole wall
time elapsed since the last sample, in sample periods (several if the computer was late: each
is counted as a missed sample), and one sample is published. Samples are stamped on the grid
of sample periods from the start (``start + k T``, wall-clock time), as a data-acquisition
board stamps them from its sample counter, so a gap between two stamps is a whole number of
periods. With no command for ``command_timeout`` s of wall time the plant applies 0 V.
"""

from __future__ import annotations

from collections.abc import Callable
from time import monotonic
from typing import Any

from .state import PlantState
from ..process import spin_once


class Realtime:
    """
    The realtime time mode of the simulation: ticks from its own loop.

    ``step`` applies the held commands over one period, ``advance`` does so and publishes the
    sample, ``first`` publishes sample 0 (the rig at rest): the simulation's.
    """

    def __init__(self, state: PlantState, step: Callable[[], float],
                 advance: Callable[[], None], first: Callable[[], None]) -> None:
        self.state = state
        self._step, self._advance, self._first = step, advance, first
        self.scheduling = 'the normal scheduler'
        """What the loop's thread runs under (``realtime_priority``)."""
        self._dt_ns = int(round(state.dt * 1e9))
        self._start_wall_ns = 0
        self._last_tick: float | None = None
        self._done = False
        self.after_tick: Callable[[float], None] | None = None
        """Called with the time right after each tick, when the period has the most time left
        (the plant's /diagnostics: ``Diagnostics.publish_if_due``)."""

    def stamp_ns(self) -> int:
        """Return the stamp of the current sample: the start's wall time plus k periods."""
        return self._start_wall_ns + self.state.samples * self._dt_ns

    def run(self, executor: Any) -> None:
        """
        Tick on the wall clock from this loop, the executor spun in between, until done.

        *Decision*: not an rclpy timer. The EventsExecutor fires a timer from a thread of its
        own, which then wakes the executor's: two wake-ups per sample, each a chance for the
        scheduler to be late. Here the executor waits for events only until the next sample is
        due (``spin_once`` with that timeout) and this thread then ticks: one wake-up. When the
        computer is late, one event is still taken per tick, so commands keep coming.
        """
        state = self.state
        self.tick()  # sample 0: starts the clock
        while not self._done:
            wait = state.started + (state.samples + 1) * state.dt - monotonic()
            if wait > 0.0:
                if not spin_once(executor, min(wait, 0.1)):
                    return
                continue
            self.tick()
            if self.after_tick is not None:
                self.after_tick(monotonic())
            if not spin_once(executor, 0.0):
                return

    def tick(self) -> None:
        """Integrate over the wall time elapsed, in whole sample periods; publish one sample."""
        state = self.state
        now = monotonic()
        if self._last_tick is None:  # the first tick starts the clock: sample 0 is now
            self._last_tick = now
            state.started = now
            self._start_wall_ns = state.node.get_clock().now().nanoseconds
            state.commands.received_at = now
            self._first()
            return
        counts = state.counts
        due = int((now - state.started) / state.dt + 0.5) - state.samples
        if due < 1:
            return  # early: no period has elapsed yet
        period = now - self._last_tick
        self._last_tick = now
        if period > counts.max_period:
            counts.max_period = period
        if due > 1:
            counts.late += 1
            counts.missed += due - 1
        commands = state.commands
        if commands.overdue(now, state.command_timeout):
            if commands.lapse():
                state.node.get_logger().error(
                    f'no command for {state.command_timeout:g} s: applying 0 V')
            commands.zero()
        for _ in range(due - 1):
            self._step()
        self._advance()
        if state.at_end():
            self._done = True
