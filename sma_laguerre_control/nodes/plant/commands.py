"""The commands a plant holds: the latest voltage of each channel, clamped, and its age."""

from __future__ import annotations

from collections.abc import Sequence


class Commands:
    """
    The latest command of each channel (zero-order hold), and whether it answers the sample.

    ``take`` clamps a value into [0, ``limit``] (NaN becomes 0 V, and each clamp is counted:
    the plant never passes on a voltage its supply cannot give). ``answered`` is True once
    every channel has a command since the last ``consume`` (lockstep: the sample may go on;
    serial: the newest sample may be answered). ``overdue`` and ``lapse`` are the realtime
    command timeout: the time of the last command is the caller's clock (``time.monotonic``).
    Nothing here allocates per sample.
    """

    def __init__(self, channels: int, limit: float) -> None:
        self.limit = limit
        self.held = [0.0] * channels
        """The voltage of each channel, as the rig or the board is to apply it."""
        self.fresh = [False] * channels
        self._zero = [0.0] * channels  # copied in: no allocation per sample
        self._unanswered = [False] * channels
        self.clamped = 0
        """Commands outside [0, limit] (NaN included), clamped."""
        self.received_at = 0.0
        """When the last command came (the caller's clock)."""
        self.commanded = False
        """Whether any command has come: the timeout is armed by the first."""
        self.lapsed = False
        """Whether the commands have lapsed (no command within the timeout)."""
        self.lapses = 0
        """How often they lapsed."""
        self.refused = 0
        """Messages of all the channels refused for their length (``take_all``)."""

    def take(self, index: int, value: float, now: float) -> bool:
        """Hold a command for channel ``index``; return True if it ends a lapse."""
        if not 0.0 <= value <= self.limit:  # NaN fails both comparisons
            self.clamped += 1
            value = 0.0 if not value >= 0.0 else self.limit
        self.held[index] = value
        self.fresh[index] = True
        self.received_at = now
        self.commanded = True
        if self.lapsed:
            self.lapsed = False
            return True
        return False

    def take_all(self, values: Sequence[float], now: float) -> bool:
        """
        Hold a command for every channel at once (wire_voltages); return True if it ends a lapse.

        A message of another length than the channels is refused whole (counted in
        ``refused``): nothing changes.
        """
        if len(values) != len(self.held):
            self.refused += 1
            return False
        ended = False
        for index in range(len(values)):
            ended = self.take(index, values[index], now) or ended
        return ended

    @property
    def answered(self) -> bool:
        """Return whether every channel has its command for this sample."""
        return False not in self.fresh

    def consume(self) -> None:
        """Start a new sample: no channel has answered it yet."""
        self.fresh[:] = self._unanswered

    def overdue(self, now: float, timeout: float) -> bool:
        """Return whether commands came once and none within ``timeout`` s of ``now``."""
        return self.commanded and now - self.received_at > timeout

    def lapse(self) -> bool:
        """Mark the commands lapsed; return True the first time (then it is counted)."""
        if self.lapsed:
            return False
        self.lapsed = True
        self.lapses += 1
        return True

    def zero(self) -> None:
        """Hold 0 V on every channel."""
        self.held[:] = self._zero
