"""
The robust profile's rig-dependent settings, from an open-loop step of the rig (ROS-free).

``tune`` prints them; the sweep and the demo tune the rig they run, and config/<rig>.yaml
holds the values for the nodes (a test checks that they are what ``tune`` recommends).

The step: from rest at ambient temperature, the supply limit (rig A: 3 V; rig B: 3 V on the
right wire) is applied and held until the output settles. A first-order-plus-dead-time model
is read off it (``fit_step``):

- ``static_gain`` = (final - initial output) / voltage step, m/V: the stroke per volt over the
  whole range, the model's static gain before anything is identified;
- ``dead_time`` = time to 5 % of the change; ``time_constant`` = time from there to 63 %.

The recommendation (``recommend``), each rule with its reason:

- **Laguerre time constant = dead time + time constant** (the time to 63 %, the step's mean
  residence time). The paper (section 2.2) asks for a pole "close to the dominant dynamic" and
  estimates it from eq. 2 or "from step responses"; Laguerre functions of that scale span the
  dead time and the lag together, as a Pade-like approximation of the delay.
- **Model period = the largest of 1, 2, 5, 10, 20, 50 ... ms not above the Laguerre time
  constant / 500** (and at least one sample): 10 ms for both rigs. An empirical rule, from the
  measured trade-off (docs/results.md, "Robustness"): a shorter period chatters (1 ms on rig A:
  58 % of the samples saturated, 323 switches between the limits per second), a longer one
  loses precision at long horizons and on rig B (20 ms: MSSE 1.3 % at Hp = 30 on rig A; 15 ms,
  what tau / 500 gives rig B: MSSE 0.7 % on rig B). At 10 ms the paper's Hp = 3 spans 30 ms,
  and each tick averages the sensor noise over 10 samples at 1 kHz.
- **Static-gain prior = the fitted static gain**, in m/V (m/V^2 with the squared model input,
  for which the voltage step is squared).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from ..core.model_input import ModelInput
from ..plant.sensor import MeasuredPlant
from ..scenario.rigs import load_rig, Rig

RESOLUTION = 500.0
"""Model periods per Laguerre time constant (see the module docstring)."""


@dataclass(frozen=True)
class StepModel:
    """A first-order-plus-dead-time model of an open-loop step."""

    static_gain: float
    """Output change per input change, m per model-input unit (m/V)."""
    dead_time: float
    """s, to 5 % of the change."""
    time_constant: float
    """s, from 5 % to 63 % of the change."""
    step: float
    """The input step, model-input units."""
    change: float
    """The output change, m."""

    @property
    def residence_time(self) -> float:
        """Return dead time + time constant (the time to 63 %), s."""
        return self.dead_time + self.time_constant


@dataclass(frozen=True)
class Recommendation:
    """The robust profile's rig-dependent settings (``LoopSettings`` fields)."""

    laguerre_time_constant: float
    """s."""
    model_period: float
    """s, a whole number of sample periods."""
    static_gain: float
    """m per model-input unit."""

    def settings(self) -> dict[str, float]:
        """Return the LoopSettings fields."""
        return {'laguerre_time_constant': self.laguerre_time_constant,
                'model_period': self.model_period, 'static_gain': self.static_gain}


def _round(value: float, digits: int = 2) -> float:
    """Round to ``digits`` significant digits (the fit is not more precise than that)."""
    if value == 0.0 or not math.isfinite(value):
        return value
    return round(value, digits - 1 - int(math.floor(math.log10(abs(value)))))


def fit_step(time: np.ndarray, voltage: np.ndarray, output: np.ndarray,
             model_input: ModelInput | str = ModelInput.VOLTAGE,
             smoothing: float = 0.05) -> StepModel:
    """
    Fit a first-order-plus-dead-time model to an open-loop step record.

    The step is where the input first changes; the output before it is the initial value, the
    mean of the last 5 % of the record the final one. The output is smoothed (a centred moving
    average of ``smoothing`` s) before the 5 % and 63 % crossings are read, so that sensor noise
    does not trigger them. Raises ValueError for a record without a step or without a response.
    """
    time = np.asarray(time, dtype=float)
    voltage = np.asarray(voltage, dtype=float)
    output = np.asarray(output, dtype=float)
    if not time.shape == voltage.shape == output.shape or time.size < 10:
        raise ValueError('a step record needs time, voltage and output of equal length, 10 '
                         'samples or more')
    if not (np.all(np.isfinite(time)) and np.all(np.isfinite(voltage))
            and np.all(np.isfinite(output))):
        raise ValueError('the step record has non-finite values')
    changed = np.nonzero(np.abs(np.diff(voltage)) > 1e-9)[0]
    if not changed.size:
        raise ValueError('the record has no input step')
    start = int(changed[0]) + 1
    if start >= time.size - 10:
        raise ValueError('the input step comes too late in the record to fit a response')
    mapping = ModelInput.parse(model_input)
    step = mapping.to_model(float(voltage[start])) - mapping.to_model(float(voltage[start - 1]))
    period = float(np.median(np.diff(time)))
    from ..analysis.criteria import moving_average
    smooth = moving_average(output, max(int(round(smoothing / period)), 1))
    initial = float(np.mean(smooth[max(start - 10, 0):start]))
    final = float(np.mean(output[-max(int(0.05 * output.size), 1):]))
    change = final - initial
    noise = float(np.std(np.diff(output))) / math.sqrt(2.0)  # white noise, whatever the drift
    if abs(change) <= max(10.0 * noise, 1e-12):
        raise ValueError(f'the output did not respond to the step (change {change:g} m)')
    progress = (smooth[start:] - initial) / change
    t0 = float(time[start - 1])
    dead = float(time[start + int(np.argmax(progress >= 0.05))]) - t0
    t63 = float(time[start + int(np.argmax(progress >= 0.632))]) - t0
    return StepModel(static_gain=change / step, dead_time=dead, time_constant=t63 - dead,
                     step=step, change=change)


def recommend(model: StepModel, sample_period: float = 1e-3) -> Recommendation:
    """Return the robust profile's settings for a step model (rules: module docstring)."""
    tau = _round(model.residence_time)
    if not tau > 0.0:
        raise ValueError(f'the step response has no time scale (time to 63 % {tau!r} s)')
    limit = tau / RESOLUTION
    preferred = max(m * 10.0 ** e for e in range(-6, 3) for m in (1.0, 2.0, 5.0)
                    if m * 10.0 ** e <= limit * (1.0 + 1e-9)) if limit >= 1e-6 else sample_period
    samples = max(int(math.floor(preferred / sample_period + 1e-9)), 1)
    return Recommendation(laguerre_time_constant=tau,
                          model_period=round(samples * sample_period, 9),
                          static_gain=_round(model.static_gain))


STEP_DURATION = 60.0
"""How long ``rig_step`` holds the step, s (both rigs settle well within it)."""


def rig_step(rig: Rig | str, voltage: float | None = None, duration: float = STEP_DURATION,
             seed: int = 0, dt: float = 1e-3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Record an open-loop step of a simulated rig through its sensor, as a user would.

    One sample at rest, then ``voltage`` (default: the supply limit; on rig B the signed
    command, positive heats the right wire) for ``duration`` s. Returns (time, voltage, output).
    """
    loaded = load_rig(rig) if isinstance(rig, str) else rig
    step = loaded.supply_limit if voltage is None else float(voltage)
    plant = MeasuredPlant(loaded.build(), loaded.make_sensor(seed))
    samples = int(round(duration / dt)) + 1
    voltages = np.full(samples, step)
    voltages[0] = 0.0
    output = np.array([plant.step(float(u), dt) for u in voltages])
    return np.arange(samples) * dt, voltages, output


def tune_rig(rig: Rig | str, model_input: ModelInput | str = ModelInput.VOLTAGE,
             sample_period: float = 1e-3) -> tuple[StepModel, Recommendation]:
    """Step a simulated rig open loop, fit the step and return (model, recommendation)."""
    time, voltage, output = rig_step(rig, dt=sample_period)
    model = fit_step(time, voltage, output, model_input)
    return model, recommend(model, sample_period)
