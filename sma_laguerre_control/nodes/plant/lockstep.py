"""
Lockstep: simulated time, one sample at a time; a sample goes on only once it is answered.

After each sample the plant waits for the command that answers it (every channel's),
however long that takes: ``lockstep_timeout`` only makes it say so and publish the same
sample again (a repeat, answered with the same command, changes nothing), so that a run is
deterministic for a seed whatever the load, and runs as fast as the loop allows. If a
recorder is in the graph (its ``recorder/progress`` has a publisher at the start), the plant
also waits while it is more than ``recorder_window`` samples behind, so that a recorder
starved of CPU slows the run instead of losing messages; one that leaves the graph is no
longer waited for (ERROR). Both backends go through this gate: the simulation steps the rig
(``run``), the serial backend answers the emulator's lockstep mode.
"""

from __future__ import annotations

from collections.abc import Callable
from time import monotonic
from typing import Any

from rclpy.task import Future

from .state import PlantState
from ..process import spin_once, spin_until
from ...contract import MEASUREMENT, RECORDER_PROGRESS
from ...core.model_rate import sample_stamp_ns


class Lockstep:
    """The lockstep time mode: the gate on answers and on the recorder, and the start."""

    def __init__(self, state: PlantState) -> None:
        self.state = state
        self.window = state.node.values['recorder_window']
        self.waiting = ''
        """Before the start: what the plant waits for (on /diagnostics)."""
        self.recorded_ns = -1
        """The latest sample stamp the recorder says it has written (``recorder/progress``)."""
        self._wait_recorder = False
        self._advance: Callable[[], None] = lambda: None
        self._finished = Future()
        self._sent = 0.0
        self._said = False

    def wait_for_start(self, executor: Any) -> bool:
        """
        Wait for the subscribers, the command publishers and the start delay; False if stopped.

        With ``wait_for_subscribers`` > 0 the plant also waits until each of its command
        topics (voltage_command, or the split's voltage_left and voltage_right) has a
        publisher: a first sample sent before the commands can reach the plant would wait the
        whole ``lockstep_timeout`` and be published again.
        """
        node = self.state.node
        wanted = node.values['wait_for_subscribers']
        topics = self.state.wiring.topics if wanted > 0 else ()
        while True:
            subscribers = node.count_subscribers(MEASUREMENT)
            silent = [t for t in topics if node.count_publishers(t) == 0]
            if subscribers >= wanted and not silent:
                break
            self.waiting = (f'{subscribers} of {wanted} {MEASUREMENT} subscribers'
                            + ''.join(f', no publisher on {t}' for t in silent))
            if not spin_once(executor, 0.05):
                return False
        self.waiting = ''
        settle = monotonic() + node.values['start_delay']
        while monotonic() < settle:
            if not spin_once(executor, 0.05):
                return False
        return True

    def begin(self) -> None:
        """Start the run: wait for the recorder from now on if one is in the graph."""
        self._wait_recorder = (self.window > 0
                               and self.state.node.count_publishers(RECORDER_PROGRESS) > 0)

    def recorder_ready(self) -> bool:
        """
        Return True unless a recorder is more than ``recorder_window`` samples behind.

        At the end of the run (the duration reached) it must have written the last sample:
        the run ends with every sample in the bag, not with a recorder's backlog.
        """
        state = self.state
        if not self._wait_recorder:
            return True
        window = 0 if state.at_end() else self.window
        if state.samples < window:
            return True
        return self.recorded_ns >= sample_stamp_ns(state.samples - window, state.dt)

    def ready(self) -> bool:
        """Return whether the sample is answered and the recorder near: it may go on."""
        return self.state.commands.answered and self.recorder_ready()

    def say_waiting(self, said: bool) -> bool:
        """Say why a sample is not answered in time (once), re-publish it; return True."""
        state = self.state
        if not state.commands.answered:
            state.counts.lockstep_timeouts += 1
            state.output.republish()
            if not said:
                t = state.samples * state.dt
                state.node.get_logger().warning(
                    f'lockstep: no command yet for the sample at t = {t:.3f} s; waiting (the '
                    'sample is re-published)', throttle_duration_sec=1.0)
            return True
        return self.say_recorder(said)

    def say_recorder(self, said: bool) -> bool:
        """Say that the plant waits for the recorder (once), or stop if it left; return True."""
        state = self.state
        t = state.samples * state.dt
        log = state.node.get_logger()
        state.counts.recorder_waits += 1
        if state.node.count_publishers(RECORDER_PROGRESS) == 0:
            self._wait_recorder = False
            log.error(f'lockstep: the recorder has left the graph at t = {t:.3f} s; no longer '
                      'waiting for it (the bag ends here)')
        elif not said:
            log.warning(f'lockstep: waiting for the recorder (it has written up to '
                        f'{self.recorded_ns * 1e-9:.3f} s of {t:.3f} s)',
                        throttle_duration_sec=1.0)
        return True

    # The simulation's lockstep run ---------------------------------------------------------
    def run(self, executor: Any, first: Callable[[], None], advance: Callable[[], None]) -> None:
        """
        Publish sample 0 (``first``), then step (``advance``) from the callbacks until done.

        *Decision*: the plant takes the next step in the callback that completes a sample's
        answer (a command, or the recorder's progress when it waited for the recorder:
        ``answer``), while the executor runs every event in between without coming back to
        this loop (``spin_until_future_complete``, 0.05 s at a time). A loop around
        ``spin_once`` would come back to Python after each of the eleven events of a composed
        sample. Every 0.05 s the loop looks for a stop, and for a sample left unanswered for
        ``lockstep_timeout`` (said, and the sample published again).
        """
        state = self.state
        self.begin()
        state.commands.consume()  # nothing before sample 0 answers it
        self._finished = Future()
        self._sent = monotonic()
        self._said = False
        self._advance = advance
        state.on_answer = self.answer
        try:
            first()  # sample 0: the rig at rest
            while not self._finished.done() and spin_until(executor, self._finished, 0.05):
                self._watch()
        finally:
            state.on_answer = None

    def answer(self) -> None:
        """Take the next step if the sample is answered and the recorder is near."""
        if self.ready():
            if self.state.at_end():
                if not self._finished.done():
                    self._finished.set_result(True)
                return
            self._advance()
            self._sent = monotonic()
            self._said = False

    def _watch(self) -> None:
        """Every 0.05 s: go on if nothing else will (a recorder that left); say a wait."""
        self.answer()
        if not self._finished.done() and not self.ready() and (
                monotonic() - self._sent > self.state.node.values['lockstep_timeout']):
            self._said = self.say_waiting(self._said)
            self._sent = monotonic()
