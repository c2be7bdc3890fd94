"""
The model period: the Laguerre network, the identifier and the law may run slower than the sampler.

The paper runs everything at the 1 kHz sample rate, with a = 0.9: a basis that spans about
10 ms, against a wire whose thermal time constant is seconds (docs/results.md). The robust
profile instead runs the Laguerre model at a *model period* of several samples, with its pole
chosen from the plant's time constant. The sample rate (measurement, command, safety) stays
1 kHz.

Decisions (tested in test_model_rate.py):

- **Which samples are model ticks** is decided from the sample time, not by counting samples:
  sample k is a tick when ``floor(t_k / T_model)`` differs from the previous sample's, and the
  first sample is one. Times are integer nanoseconds, so that no rounding decides a tick. In
  lockstep the sample times are ``round(k T)`` (as the plant stamps them, and the offline
  loop) and the ticks fall every ``T_model / T`` samples from sample 0; in realtime two nodes
  that see the same stamps tick on the same samples even if one of them missed a sample. With
  a model period of one sample every sample is a tick, whatever the stamps.
- **The filter is driven by the mean model input over the period** that ends at the tick: the
  inputs actually applied over the samples since the previous tick (after saturation and any
  clamping by the driver, as in the paper's anti-windup argument). With a period of one sample
  this is the paper's ``l_k = A l_(k-1) + B m(u_(k-1))``, to the bit.
- **A missed sample** (realtime, on a loaded computer): the plant stamps samples on the grid of
  sample periods and integrates over the periods it missed with the command it held, so a
  sample whose stamp is n periods after the previous one carries an input applied for n
  periods. It counts n times in the period's mean input, and with a model period of one
  sample the filter advances n times with it; when a gap spans several model ticks the filter
  advances once per elapsed model period with the mean. The Laguerre state thus follows the
  time the inputs were applied for, in the identifier and the controller alike (both see the
  same stamps). Lockstep and the offline loop never have gaps: their path is unchanged. A
  gap of more than ``MAX_GAP`` periods, or a stamp older than the previous one, is no missed
  sample but a jump of the clock (a plant restarted, another publisher, a stamp far in the
  future): it counts as one period (``time_jumps``), so that no stamp can make the state
  advance for hours.
- **The law acts at ticks only and the command is held in between**, as the robustness study
  did; Hp counts model ticks. Acting every sample with the state of the last tick
  (``LoopSettings.hold_command`` off) was measured against it: more chatter (docs/results.md,
  "Levers").
"""

from __future__ import annotations

import math

from .laguerre import FloatArray, LaguerreFilter
from .model_input import ModelInput

NANOSECONDS = 1_000_000_000
MAX_GAP = 1000
"""Gaps of more sample periods than this are jumps of the clock, not missed samples."""


def period_ns(seconds: float, what: str = 'period') -> int:
    """Return a period in integer nanoseconds (refusing what is not a positive finite time)."""
    if not math.isfinite(seconds) or seconds <= 0.0:
        raise ValueError(f'{what} must be a finite time > 0 s, got {seconds!r}')
    value = int(round(seconds * NANOSECONDS))
    if value < 1:
        raise ValueError(f'{what} must be at least 1 ns, got {seconds!r} s')
    return value


def sample_stamp_ns(k: int, sample_period: float) -> int:
    """Return the stamp of sample k in integer nanoseconds, as the lockstep plant stamps it."""
    return int(round(k * sample_period * 1e9))


def samples_per_tick(sample_period: float, model_period: float | None) -> int:
    """
    Return how many samples one model period holds (1: every sample is a tick).

    ``model_period`` None or 0 means the sample period. Refuses a model period shorter than the
    sample period, or one that is not a whole number of sample periods (its ticks would fall
    unevenly).
    """
    period_ns(sample_period, 'sample period')
    if model_period is None or model_period == 0.0:
        return 1
    period_ns(model_period, 'model period')
    ratio = model_period / sample_period
    samples = int(round(ratio))
    if samples < 1 or abs(ratio - samples) > 1e-9 * samples:
        raise ValueError(
            f'model period must be a whole number (>= 1) of sample periods of '
            f'{sample_period:g} s, got {model_period!r} s')
    return samples


class ModelState:
    """
    The Laguerre state at the model period, driven by the applied input.

    ``observe(stamp_ns, applied)`` adds the voltage applied over the sample that ends at
    ``stamp_ns`` (integer nanoseconds); at a model tick it advances the filter with the mean
    model input of the period and returns True. The offline loop and both nodes that hold a
    Laguerre state (identifier, controller) use this object, so they tick on the same samples.

    Parameters
    ----------
    laguerre:
        The Laguerre filter (its pole is the pole at the model period).
    model_input:
        What the model takes as input (voltage or signed squared voltage).
    sample_period, model_period:
        Seconds; ``model_period`` None or 0: every sample (the paper).

    """

    def __init__(self, laguerre: LaguerreFilter, model_input: ModelInput | str,
                 sample_period: float, model_period: float | None = None,
                 average_output: bool = False) -> None:
        self.filter = laguerre
        self.model_input = ModelInput.parse(model_input)
        self.samples_per_tick = samples_per_tick(sample_period, model_period)
        self._every = self.samples_per_tick == 1  # every sample is a tick (the paper)
        self._sample = period_ns(sample_period)
        self._gap_limit = self._sample + self._sample // 2  # beyond: a missed sample
        self._previous: int | None = None
        self.missed = 0
        """Sample periods missed (gaps in the stamps), since creation."""
        self.time_jumps = 0
        """Stamps that went back, or forward by more than MAX_GAP periods, since creation."""
        self._period = (period_ns(sample_period) if self._every
                        else period_ns(model_period or 0.0, 'model period'))
        self._average_output = bool(average_output)
        self._last: int | None = None
        self._sum = 0.0
        self._output_sum = 0.0
        self._count = 0
        self._extra = 0
        self.mean = 0.0
        """The mean model input of the last model period (what drove the filter)."""
        self.output = 0.0
        """The measurement of the last tick: at the tick, or the mean over its period."""

    @property
    def state(self) -> FloatArray:
        """Return the Laguerre state of the last tick (read-only view)."""
        return self.filter.state

    @property
    def period(self) -> float:
        """Return the model period, s."""
        return self._period / NANOSECONDS

    def observe(self, stamp_ns: int, applied: float, measurement: float = 0.0) -> bool:
        """Add the input applied over the sample ending at stamp_ns; True at a model tick."""
        previous = self._previous
        self._previous = stamp_ns
        if previous is not None and not 0 < stamp_ns - previous <= self._gap_limit:
            if self._gap_limit < stamp_ns - previous <= MAX_GAP * self._sample:
                return self._observe_gap(stamp_ns, previous, applied, measurement)
            self.time_jumps += 1
        model = self.model_input.to_model(applied)
        self._sum += model
        self._output_sum += measurement
        self._count += 1
        if not self._every:
            index = stamp_ns // self._period
            if index == self._last:
                return False
            self._last = index
        self._tick(measurement, 1)
        return True

    def _tick(self, measurement: float, advances: int) -> None:
        self.mean = self._sum / self._count
        self.output = (self._output_sum / self._outputs() if self._average_output
                       else measurement)
        self._sum = 0.0
        self._output_sum = 0.0
        self._count = 0
        self._extra = 0
        for _ in range(advances):
            self.filter.advance(self.mean)

    def _outputs(self) -> int:
        return self._count - self._extra

    def _observe_gap(self, stamp_ns: int, previous: int, applied: float,
                     measurement: float) -> bool:
        """Take a sample n > 1 periods after the previous one (see the module docstring)."""
        periods = (stamp_ns - previous + self._sample // 2) // self._sample
        self.missed += periods - 1
        self._sum += periods * self.model_input.to_model(applied)
        self._output_sum += measurement
        self._count += periods
        self._extra += periods - 1  # counted in the input's mean, not in the output's
        if self._every:
            self._tick(measurement, periods)
            return True
        index = stamp_ns // self._period
        if index == self._last:
            return False
        ticks = 1 if self._last is None else index - self._last
        self._last = index
        self._tick(measurement, ticks)
        return True

    def reset(self) -> None:
        """Zero the state and forget the period under way."""
        self.filter.reset()
        self._last = None
        self._previous = None
        self._extra = 0
        self._sum = 0.0
        self._output_sum = 0.0
        self._count = 0
        self.mean = 0.0
        self.output = 0.0
