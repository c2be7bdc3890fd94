"""
The sample guard: what a measurement must look like before it reaches the identifier and the law.

ROS-free; the offline loop and both nodes that hold a Laguerre state (identifier, controller)
run the same guard with the same settings on the same samples, so that they take the same
decisions and their Laguerre states stay equal.

A sample (y, u) -- the measurement and the input applied over the period before it -- is

- **bad** if y is not finite, lies outside [``measurement_min``, ``measurement_max``] (the
  rig's physical range), or differs from the last good measurement by more than
  ``max_step`` per sample since (faster than the plant can move: a glitch, a bad cable), or if
  u is not finite or |u| exceeds ``input_limit``. In the Laguerre state a bad y is replaced
  by the last good one and a bad u by the last good input (a plausible u is always used: the
  plant applied it). A bad sample is not fed to the identifier (nor
  is any model period that holds one), and does not move the command: it is held. Counted.
- a **sensor fault** after ``fault_samples`` consecutive bad samples, or when y has been
  bit-identical for ``stuck_time`` s while the applied input moved by ``stuck_input`` V or
  more (a stuck sensor: a real one is never that still while the wire is driven). During a
  fault the command is the safe one (0 V within the limits), and the identifier rests. It
  ends after ``recovery_samples`` consecutive samples that are in range, mutually consistent
  (within ``max_step`` of each other) and, after a stuck fault, not the stuck value.

The defaults suit both rigs of the paper: the simulated wire moves at most 12 um per 1 ms
sample (a 3 V step from rest, noise included), so ``max_step`` = 0.1 mm is 8 times that; the
range covers rig A's 4.3 mm stroke with margin (rig B's config sets its own).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

GOOD = 0
"""The sample is used."""
BAD = 1
"""The sample is replaced by the last good one; the command is held."""
FAULT = 2
"""A sensor fault: the safe command."""


@dataclass(frozen=True)
class GuardSettings:
    """The sample guard's bounds (see the module docstring); units SI."""

    measurement_min: float = -1e-3
    """Lowest physical measurement, m."""
    measurement_max: float = 6e-3
    """Highest physical measurement, m."""
    max_step: float = 1e-4
    """Largest change the plant can make in one sample, m."""
    input_limit: float = 48.0
    """Largest plausible |applied input|, V."""
    fault_samples: int = 20
    """Consecutive bad samples that make a sensor fault."""
    recovery_samples: int = 20
    """Consecutive good samples that end a sensor fault."""
    stuck_time: float = 0.5
    """Bit-identical measurements for this long, while the input moves, are a fault, s (0: off)."""
    stuck_input: float = 0.5
    """The input change, V, that makes identical measurements a stuck sensor."""

    def check(self) -> None:
        """Raise ValueError naming the first bound that makes no sense."""
        for name in ('measurement_min', 'measurement_max', 'max_step', 'input_limit',
                     'stuck_time', 'stuck_input'):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f'{name} must be finite, got {getattr(self, name)!r}')
        if not self.measurement_min < self.measurement_max:
            raise ValueError(f'measurement_min ({self.measurement_min:g} m) must be below '
                             f'measurement_max ({self.measurement_max:g} m)')
        if self.max_step <= 0.0 or self.input_limit <= 0.0:
            raise ValueError('max_step and input_limit must be > 0')
        if self.fault_samples < 1 or self.recovery_samples < 1:
            raise ValueError('fault_samples and recovery_samples must be >= 1')
        if self.stuck_time < 0.0 or self.stuck_input < 0.0:
            raise ValueError('stuck_time and stuck_input must be >= 0')


RANGES = {'single_wire': (-1e-3, 6e-3), 'antagonistic': (-3e-3, 3e-3)}
"""The physical measurement range of each kind of rig, m: rig A's 4.3 mm stroke and rig B's
-1.3..+2.0 mm at full effort on one side, with margin (config/ sets the same for the nodes)."""


def for_rig(kind: str, **changes: float) -> GuardSettings:
    """Return the guard settings for a kind of rig ('single_wire' or 'antagonistic')."""
    low, high = RANGES[kind]
    fields: dict[str, Any] = {'measurement_min': low, 'measurement_max': high, **changes}
    return GuardSettings(**fields)


class SampleGuard:
    """
    Classify each sample as GOOD, BAD or FAULT and give the values to use in its place.

    ``check(y, u)`` returns the class; ``measurement`` and ``applied`` are then the values the
    Laguerre state takes (the sample's own when GOOD, the last good ones otherwise), and
    ``clean_period`` says whether the model period under way has been free of bad samples
    (``tick()`` starts a new one). Allocation-free: fit for 1 kHz.
    """

    def __init__(self, settings: GuardSettings | None = None, dt: float = 1e-3) -> None:
        self.settings = settings or GuardSettings()
        self.settings.check()
        s = self.settings
        self._low, self._high = s.measurement_min, s.measurement_max
        self._step, self._input_limit = s.max_step, s.input_limit
        self._fault_samples, self._recovery = s.fault_samples, s.recovery_samples
        self._stuck_samples = int(math.ceil(s.stuck_time / dt)) if s.stuck_time > 0.0 else 0
        self._stuck_input = s.stuck_input
        self.measurement = 0.0
        """The measurement to use for the last sample (m)."""
        self.applied = 0.0
        """The applied input to use for the last sample (V)."""
        self.status = GOOD
        self.bad_samples = 0
        """Samples found bad (counted once each, faults included)."""
        self.faults = 0
        """Sensor faults declared."""
        self.stuck_faults = 0
        """Of which, stuck sensors."""
        self.reason = ''
        """Why the last bad sample or fault was declared."""
        self.clean_period = True
        self._have_good = False
        self._since_good = 0
        self._bad_run = 0
        self._good_run = 0
        self._previous = math.nan
        self._same = 0
        self._input_low = math.inf
        self._input_high = -math.inf
        self._stuck_value = math.nan
        self._fault = False

    @property
    def fault(self) -> bool:
        """Return whether a sensor fault is in force."""
        return self._fault

    def tick(self) -> None:
        """Start a new model period (after the caller has used ``clean_period``)."""
        self.clean_period = True

    def check(self, y: float, u: float) -> int:
        """Classify the sample (y m, u V); return GOOD, BAD or FAULT."""
        u_ok = -self._input_limit <= u <= self._input_limit  # NaN fails
        in_range = self._low <= y <= self._high  # NaN fails
        if u_ok:
            self.applied = u  # the input is judged on its own: the plant did apply it
        if self._fault:
            return self._while_fault(y, u, u_ok, in_range)
        if not u_ok:
            return self._bad(f'applied input {u!r} V is not within +-{self._input_limit:g} V')
        if not in_range:
            return self._bad(f'measurement {y!r} m is outside [{self._low:g}, {self._high:g}] m')
        if self._have_good and abs(y - self.measurement) > self._step * (self._since_good + 1):
            return self._bad(f'measurement jumped by {y - self.measurement:+.3g} m in '
                             f'{self._since_good + 1} samples (max_step {self._step:g} m)')
        if self._stuck_samples and self._stuck(y, u):
            self.stuck_faults += 1
            self._stuck_value = y
            return self._declare(f'measurement stuck at {y!r} m for {self._same} samples while '
                                 f'the input moved by {self._input_high - self._input_low:.3g} V')
        self.measurement = y
        self._have_good = True
        self._since_good = 0
        self._bad_run = 0
        self.status = GOOD
        return GOOD

    def _stuck(self, y: float, u: float) -> bool:
        if y == self._previous:
            self._same += 1
            if u < self._input_low:
                self._input_low = u
            if u > self._input_high:
                self._input_high = u
        else:
            self._same = 0
            self._input_low = self._input_high = u
        self._previous = y
        return (self._same >= self._stuck_samples
                and self._input_high - self._input_low >= self._stuck_input)

    def _bad(self, reason: str) -> int:
        self.bad_samples += 1
        self.reason = reason
        self.clean_period = False
        self._since_good += 1
        self._bad_run += 1
        if self._bad_run >= self._fault_samples:
            return self._declare(f'{self._bad_run} consecutive bad samples; last: {reason}')
        self.status = BAD
        return BAD

    def _declare(self, reason: str) -> int:
        self._fault = True
        self.faults += 1
        self.reason = reason
        self.clean_period = False
        self._good_run = 0
        self._previous = math.nan
        self.status = FAULT
        return FAULT

    def _while_fault(self, y: float, u: float, u_ok: bool, in_range: bool) -> int:
        self.clean_period = False
        consistent = abs(y - self._previous) <= self._step  # NaN (the first) fails
        if u_ok and in_range and consistent and y != self._stuck_value:
            self._good_run += 1
        else:
            self._good_run = 0
        self._previous = y
        if self._good_run >= self._recovery:
            self._fault = False
            self._stuck_value = math.nan
            self._same = 0
            self._input_low, self._input_high = math.inf, -math.inf
            self._bad_run = 0
            self._since_good = 0
            self.measurement = y
            self.status = GOOD
            return GOOD
        self.bad_samples += 1
        self.status = FAULT
        return FAULT
