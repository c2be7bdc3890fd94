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

A hand (``tune_hand``) is tuned joint by joint, each from its own step, for a parameter file
with per-joint keys (``index.laguerre_time_constant``, ``index.static_gain``) and one
``model_period`` for the hand (``HandTuning``: the smallest of the joints', and why);
``hand_config_mismatches`` checks that a parameter file holds them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..core.model_input import ModelInput
from ..plant.hand import joint_seeds
from ..plant.sensor import MeasuredPlant
from ..scenario.hands import HandRig, load_hand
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


@dataclass(frozen=True)
class JointTuning:
    """One joint's open-loop step, its model and its own recommendation."""

    name: str
    model: StepModel
    recommendation: Recommendation


@dataclass(frozen=True)
class HandTuning:
    """
    The robust profile's settings of each joint of a hand, for a ROS parameter file.

    Per joint ``<joint>.laguerre_time_constant`` and ``<joint>.static_gain`` (its own step's),
    and one ``model_period`` for the hand: the smallest of the joints' recommendations. The
    rule gives each joint the largest preferred period not above its tau / 500; the smallest of
    those is the largest that every joint's rule allows, and one model period lets a batched
    controller tick every joint on one timer.
    """

    joints: tuple[JointTuning, ...]
    model_period: float
    """s, the smallest of the joints' recommended model periods."""

    def joint(self, name: str) -> JointTuning:
        """Return a joint's tuning by name."""
        for joint in self.joints:
            if joint.name == name:
                return joint
        raise KeyError(f'no joint {name!r}; the joints are {[j.name for j in self.joints]}')

    def joint_settings(self, name: str) -> dict[str, float]:
        """Return one joint's LoopSettings fields (with the hand's model period)."""
        recommendation = self.joint(name).recommendation
        return {'laguerre_time_constant': recommendation.laguerre_time_constant,
                'model_period': self.model_period,
                'static_gain': recommendation.static_gain}

    def settings(self) -> dict[str, float]:
        """Return the ROS parameters: ``model_period`` and ``<joint>.<setting>``, in order."""
        out = {'model_period': self.model_period}
        for joint in self.joints:
            out[f'{joint.name}.laguerre_time_constant'] = (
                joint.recommendation.laguerre_time_constant)
            out[f'{joint.name}.static_gain'] = joint.recommendation.static_gain
        return out


def tune_hand(hand: HandRig | str, model_input: ModelInput | str = ModelInput.VOLTAGE,
              sample_period: float = 1e-3, voltage: float | None = None) -> HandTuning:
    """
    Step each joint of a hand open loop, alone, and return the settings of each (``HandTuning``).

    Each joint's step is ``rig_step`` of its own rig (as ``tune`` steps rig B: the supply limit
    on the right wire of a pair), through its sensor seeded as the measured hand of seed 0
    seeds it; the joints are independent, so a joint stepped alone is that joint in the hand.
    """
    loaded = load_hand(hand) if isinstance(hand, str) else hand
    seeds = joint_seeds(0, len(loaded.joints))
    joints = []
    for joint, seed in zip(loaded.joints, seeds):
        assert seed is not None  # derived from 0
        time, volts, output = rig_step(joint.rig, voltage, seed=seed, dt=sample_period)
        model = fit_step(time, volts, output, model_input)
        joints.append(JointTuning(joint.name, model, recommend(model, sample_period)))
    period = min(j.recommendation.model_period for j in joints)
    return HandTuning(tuple(joints), period)


def flat_parameters(parameters: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    """Return ROS parameters with nested mappings joined by dots: {'index.static_gain': ...}."""
    out: dict[str, Any] = {}
    for key, value in parameters.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            out.update(flat_parameters(value, f'{name}.'))
        else:
            out[name] = value
    return out


def hand_config_mismatches(config: Path | str, tuning: HandTuning | None = None,
                           node: str = '/**') -> list[str]:
    """
    Return what a hand's parameter file lacks or holds otherwise than ``tune`` recommends.

    ``config`` is a ROS parameter file (config/hand.yaml); the settings are read from
    ``node``'s ``ros__parameters`` (default ``/**``, as the shipped files hold them), nested
    (``index: {static_gain: ...}``) or dotted (``index.static_gain``). ``tuning`` defaults to
    ``tune_hand('hand')``. An empty list: the file holds every setting as recommended.
    """
    import yaml
    tuning = tuning or tune_hand('hand')
    path = Path(config)
    document = yaml.safe_load(path.read_text())
    try:
        parameters = document[node]['ros__parameters']
    except (KeyError, TypeError):
        return [f'{path}: no {node} ros__parameters']
    held = flat_parameters(parameters)
    problems = []
    for name, value in tuning.settings().items():
        if name not in held:
            problems.append(f'{path}: {node} {name}: missing; tune recommends {value!r}')
        elif held[name] != value:
            problems.append(f'{path}: {node} {name}: {held[name]!r}; tune recommends {value!r}')
    return problems
