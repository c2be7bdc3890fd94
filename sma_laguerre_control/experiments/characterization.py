"""
Open-loop characterisation of the simulated rigs: the protocols and the figures they yield.

Used by the ``characterize`` executable (which adds plots) and by the tests, so that the
figures printed, plotted and tested come from the same runs. ROS-free; numpy only.

``figures`` measures rigs A and B; ``hand_figures`` each joint of a hand (its stroke each way,
its cooling, and that driving it moves no other joint).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
import math

import numpy as np


from ..plant import AntagonisticPair, Hand, SingleWire, split_by_sign
from ..scenario.hands import HandRig, load_hand
from ..scenario.rigs import load_rig, Rig

DT = 1e-3
"""Sample period of every protocol, s (the paper's 1 kHz)."""


@dataclass
class Record:
    """Signals of an open-loop run of rig A, one row per sample."""

    time: np.ndarray
    voltage: np.ndarray
    displacement: np.ndarray
    temperature: np.ndarray
    current: np.ndarray
    austenite_fraction: np.ndarray


def run_single_wire(voltages: Sequence[float] | np.ndarray, rig: SingleWire | None = None,
                    air_speed: np.ndarray | None = None) -> Record:
    """Apply a voltage per sample to rig A (a new one unless given) and record it."""
    rig = rig or SingleWire(load_rig('single_wire'))
    volts = np.asarray(voltages, dtype=float)
    n = volts.shape[0]
    out = {name: np.empty(n) for name in
           ('displacement', 'temperature', 'current', 'austenite_fraction')}
    for k in range(n):
        if air_speed is not None:
            rig.air_speed = float(air_speed[k])
        out['displacement'][k] = rig.step(float(volts[k]), DT)
        out['temperature'][k] = rig.temperature
        out['current'][k] = rig.current
        out['austenite_fraction'][k] = rig.austenite_fraction
    return Record(np.arange(1, n + 1) * DT, volts, **out)


def ramps(levels: Sequence[float], rate: float) -> np.ndarray:
    """Return a voltage per sample that ramps linearly through levels at rate (V/s)."""
    pieces = []
    for start, end in zip(levels[:-1], levels[1:]):
        samples = max(int(round(abs(end - start) / rate / DT)), 1)
        pieces.append(np.linspace(start, end, samples, endpoint=False))
    pieces.append(np.array([levels[-1]]))
    return np.concatenate(pieces)


def holds(levels: Sequence[float], seconds: float) -> np.ndarray:
    """Return a voltage per sample holding each level for the given time."""
    return np.repeat(np.asarray(levels, dtype=float), int(round(seconds / DT)))


MAJOR_AND_MINOR_LOOPS = (0.0, 3.0, 0.0, 2.6, 1.6, 2.4, 1.9, 2.25, 0.0)
"""Voltage turning points of the quasi-static loops of Fig. 4 (a major loop, then minor ones)."""


@dataclass
class PairRecord:
    """Signals of an open-loop run of rig B."""

    time: np.ndarray
    command: np.ndarray
    """Signed input, V: negative heats the left wire, positive the right one."""
    displacement: np.ndarray
    temperature_left: np.ndarray
    temperature_right: np.ndarray


def run_pair(commands: np.ndarray, rig: AntagonisticPair | None = None) -> PairRecord:
    """Apply a signed command per sample to rig B (split by sign) and record it."""
    rig = rig or AntagonisticPair(load_rig('antagonistic'))
    n = commands.shape[0]
    x = np.empty(n)
    t_left = np.empty(n)
    t_right = np.empty(n)
    for k in range(n):
        left, right = split_by_sign(float(commands[k]))
        x[k] = rig.step(left, right, DT)
        t_left[k] = rig.left.temperature
        t_right[k] = rig.right.temperature
    return PairRecord(np.arange(1, n + 1) * DT, commands, x, t_left, t_right)


def sine(amplitude: float, period: float, cycles: float) -> np.ndarray:
    """Return amplitude sin(2 pi t / period) per sample."""
    n = int(round(cycles * period / DT))
    return amplitude * np.sin(2.0 * math.pi * np.arange(n) * DT / period)


@dataclass
class Figures:
    """The numbers the rigs must show (docs/rigs.md; the tests hold them to their ranges)."""

    current_at_3v: float
    stroke_at_3v: float
    time_to_90_percent: float
    cooling_time_to_10_percent: float
    from_below: float
    from_above: float
    return_point_error: float
    stroke_in_breeze: float
    breeze_air_speed: float
    pair_right: float
    pair_left: float
    pair_zero_input_ratio: float
    pair_max: float
    pair_min: float
    pair_zero_input: list[float] = field(default_factory=list)

    def lines(self) -> list[str]:
        """Return the figures as printable lines."""
        return [
            f'rig A, 3 V from ambient, still air: current {self.current_at_3v:.3f} A, stroke '
            f'{self.stroke_at_3v * 1e3:.3f} mm, 90 % of it after {self.time_to_90_percent:.2f} s',
            f'rig A, cooling at 0 V from full stroke to 10 % of it: '
            f'{self.cooling_time_to_10_percent:.2f} s',
            f'rig A, hysteresis at a steady 2.2 V: {self.from_below * 1e3:.3f} mm reached from '
            f'below, {self.from_above * 1e3:.3f} mm from above',
            f'rig A, return-point memory (1.8 V, 2.4 V, 1.8 V, 2.4 V): the two 2.4 V plateaus '
            f'differ by {100 * self.return_point_error:.3f} % of the stroke',
            f'rig A, breeze {self.breeze_air_speed:g} m/s: stroke at 3 V '
            f'{self.stroke_in_breeze * 1e3:.3f} mm',
            f'rig B, 3 V on one wire: right {self.pair_right * 1e3:+.3f} mm, left '
            f'{self.pair_left * 1e3:+.3f} mm',
            f'rig B, slow sine (3 V, 120 s): displacement {self.pair_min * 1e3:+.3f} to '
            f'{self.pair_max * 1e3:+.3f} mm; at zero input '
            + ', '.join(f'{v * 1e3:+.3f}' for v in self.pair_zero_input)
            + f' mm, {100 * self.pair_zero_input_ratio:.0f} % of the maximum',
        ]


BREEZE = 0.15
"""Air speed of the breeze figure, m/s (sim/disturbances/air_blow.yaml)."""
PAIR_SINE_PERIOD = 120.0
"""Period of the slow sine of Fig. 13, s."""


def settle(record: Record) -> float:
    """Return the mean displacement over the last second of a record."""
    return float(np.mean(record.displacement[-int(1.0 / DT):]))


def figures(rig_a: Rig | None = None, rig_b: Rig | None = None) -> Figures:
    """Run the characterisation protocols and return the figures."""
    rig_a = rig_a or load_rig('single_wire')
    rig_b = rig_b or load_rig('antagonistic')
    heat = run_single_wire(holds([3.0], 40.0), SingleWire(rig_a))
    stroke = settle(heat)
    t90 = float(heat.time[np.argmax(heat.displacement >= 0.9 * stroke)])
    wire = SingleWire(rig_a)
    run_single_wire(holds([3.0], 40.0), wire)
    cool = run_single_wire(holds([0.0], 60.0), wire)
    below = np.nonzero(cool.displacement < 0.1 * stroke)[0]
    cooling = float(cool.time[below[0]]) if below.size else math.inf
    from_below = settle(run_single_wire(holds([0.0, 2.2], 40.0), SingleWire(rig_a)))
    from_above = settle(run_single_wire(holds([3.0, 2.2], 40.0), SingleWire(rig_a)))
    memory = run_single_wire(holds([1.8, 2.4, 1.8, 2.4], 40.0), SingleWire(rig_a))
    plateau = int(40.0 / DT)
    first = float(np.mean(memory.displacement[2 * plateau - 1000:2 * plateau]))
    second = float(memory.displacement[-1000:].mean())
    breezy = SingleWire(rig_a)
    breezy.air_speed = BREEZE
    breeze = settle(run_single_wire(holds([3.0], 40.0), breezy))
    right = run_pair(holds([3.0], 20.0), AntagonisticPair(rig_b)).displacement[-1]
    left = run_pair(holds([-3.0], 20.0), AntagonisticPair(rig_b)).displacement[-1]
    pair = run_pair(sine(3.0, PAIR_SINE_PERIOD, 3.0), AntagonisticPair(rig_b))
    last = slice(-int(PAIR_SINE_PERIOD / DT), None)
    x, u = pair.displacement[last], pair.command[last]
    crossings = np.nonzero(np.diff(np.signbit(u)))[0]
    zero_input = [float(x[i]) for i in crossings]
    extreme = max(abs(float(x.max())), abs(float(x.min())))
    return Figures(
        current_at_3v=float(heat.current[-1]), stroke_at_3v=stroke, time_to_90_percent=t90,
        cooling_time_to_10_percent=cooling, from_below=from_below, from_above=from_above,
        return_point_error=abs(second - first) / stroke, stroke_in_breeze=breeze,
        breeze_air_speed=BREEZE, pair_right=float(right), pair_left=float(left),
        pair_zero_input_ratio=max(abs(v) for v in zero_input) / extreme,
        pair_max=float(x.max()), pair_min=float(x.min()), pair_zero_input=zero_input)


HAND_HOLD = 20.0
"""How long the hand's protocol holds the supply limit on a wire, s (as rig B's figure)."""
HAND_COOL = 40.0
"""How long it then holds 0 V, s (every finger comes to rest well within it)."""
COUPLING_HOLD = 5.0
"""How long the coupling check drives one joint alone, s (it has moved by then)."""


@dataclass
class JointFigures:
    """
    The open-loop figures of one joint of a hand.

    ``positive`` is the supply limit on the right wire of a pair (or on a single wire),
    ``negative`` on the left wire (NaN for a single wire): the stroke after ``HAND_HOLD`` s
    from rest, the time to 90 % of it, the cooling time at 0 V (from the cut until the
    displacement stays within 10 % of the stroke of where it comes to rest) and that rest.
    """

    name: str
    kind: str
    stroke_positive: float
    stroke_negative: float
    rise_positive: float
    rise_negative: float
    cooling_positive: float
    cooling_negative: float
    rest_positive: float
    rest_negative: float
    peak_temperature: float
    """degC, the hottest any of its wires got."""
    peak_current: float
    """A, the most any of its wires drew."""
    coupling: float
    """m, the largest displacement of any other joint while this one alone was driven."""

    def line(self) -> str:
        """Return the figures as one printable line."""
        text = (f'{self.name}: stroke {self.stroke_positive * 1e3:+.3f} mm (90 % after '
                f'{self.rise_positive:.1f} s, cooled in {self.cooling_positive:.1f} s to '
                f'{self.rest_positive * 1e3:+.3f} mm)')
        if self.kind == 'antagonistic':
            text += (f', {self.stroke_negative * 1e3:+.3f} mm (90 % after '
                     f'{self.rise_negative:.1f} s, cooled in {self.cooling_negative:.1f} s to '
                     f'{self.rest_negative * 1e3:+.3f} mm)')
        return (text + f'; at most {self.peak_temperature:.0f} degC, {self.peak_current:.3f} A;'
                f' other joints moved {self.coupling * 1e3:.3f} mm')


@dataclass
class HandFigures:
    """The open-loop figures of each joint of a hand (``hand_figures``)."""

    joints: list[JointFigures]

    def joint(self, name: str) -> JointFigures:
        """Return one joint's figures."""
        return next(j for j in self.joints if j.name == name)

    def lines(self) -> list[str]:
        """Return the figures as printable lines, one per joint."""
        return [j.line() for j in self.joints]


def run_hand(hand: Hand, commands: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Apply a row of K signed commands per sample; return displacement, temperature, current."""
    n = commands.shape[0]
    x = np.empty((n, len(hand.joints)))
    temperature = np.empty((n, hand.channels))
    current = np.empty((n, hand.channels))
    for k in range(n):
        x[k] = hand.apply(hand.split(commands[k]), DT)
        temperature[k] = hand.temperatures
        current[k] = hand.currents
    return x, temperature, current


def _step_figures(x: np.ndarray, hold: int) -> tuple[float, float, float, float]:
    """Return (stroke, time to 90 %, cooling time, rest) of one joint's step and cooling."""
    stroke = float(x[hold - 1])
    rise = float((np.argmax(np.abs(x[:hold]) >= 0.9 * abs(stroke)) + 1) * DT)
    cooling = x[hold:]
    rest = float(cooling[-1])
    away = np.nonzero(np.abs(cooling - rest) > 0.1 * abs(stroke - rest))[0]
    cooled = float((away[-1] + 1) * DT) if away.size else 0.0
    return stroke, rise, cooled, rest


def hand_figures(rig: HandRig | None = None) -> HandFigures:
    """
    Run the hand's open-loop protocols and return each joint's figures.

    Every joint at once (they are independent: test_hand.py checks it to the bit): the supply
    limit on the right wire (a single wire: its wire) for ``HAND_HOLD`` s from rest, then 0 V
    for ``HAND_COOL`` s; then, on a new hand, the same on the left wires. Then each joint alone
    for ``COUPLING_HOLD`` s on a new hand, the others at 0 V: how far the others moved.
    """
    rig = rig or load_hand('hand')
    limit = rig.supply_limit
    hold, cool = int(round(HAND_HOLD / DT)), int(round(HAND_COOL / DT))
    pairs = np.array([joint.kind == 'antagonistic' for joint in rig.joints])
    runs = {}
    for sign in (1.0, -1.0):
        level = np.where(pairs, sign * limit, limit if sign > 0 else 0.0)
        commands = np.vstack([np.tile(level, (hold, 1)), np.zeros((cool, len(rig.joints)))])
        runs[sign] = run_hand(rig.build(), commands)
    figures = []
    slices = rig.build().slices
    for k, joint in enumerate(rig.joints):
        wires = slices[k]
        positive = _step_figures(runs[1.0][0][:, k], hold)
        negative = (_step_figures(runs[-1.0][0][:, k], hold) if pairs[k]
                    else (math.nan,) * 4)
        alone = np.zeros((int(round(COUPLING_HOLD / DT)), len(rig.joints)))
        alone[:, k] = limit
        others = np.delete(run_hand(rig.build(), alone)[0], k, axis=1)
        figures.append(JointFigures(
            joint.name, joint.kind, positive[0], negative[0], positive[1], negative[1],
            positive[2], negative[2], positive[3], negative[3],
            peak_temperature=max(float(runs[s][1][:, wires].max()) for s in runs),
            peak_current=max(float(runs[s][2][:, wires].max()) for s in runs),
            coupling=float(np.abs(others).max()) if others.size else 0.0))
    return HandFigures(figures)
