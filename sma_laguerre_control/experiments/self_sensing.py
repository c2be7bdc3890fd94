"""
Self-sensing on rig A, offline: the wire resistance R = V / I - R_lead as a displacement sensor.

On the simulated rig (``plant.wire``) the wire's own resistance is
``R_M [1 - (1 - rho_A/rho_M) xi_A] (l / l0)^2``: it falls from 6.6 ohm (martensite, at rest)
to about 5.7 ohm (austenite, full stroke) as the wire transforms and shortens. Under a dead
weight both R and the displacement are functions of the austenite fraction alone (the
oriented martensite is consumed and formed in proportion at the constant stress), so the map
R -> displacement is single-valued: the hysteresis is between the temperature and both of
them, not between R and the displacement. One map serves heating and cooling: cubics fitted to
the noise-free sweep's heating and cooling halves separately leave 0.2 um RMS each and agree
to 0.1 %, so separate branches would not help; the calibration records its residual on each
branch (``Calibration.residual_heating``, ``residual_cooling``). A quadratic, not a cubic: on
a noisy sweep the cubic fits the noise (noise-free evaluation error 25 um against 7 um).

- ``calibrate(rig)``: an open-loop triangle sweep of the voltage, ``SENSE_VOLTAGE`` to the
  supply limit and back, twice, measured with Gaussian noise on V and I (std a fraction of the
  reading, seeded), filtered as ``estimate`` filters, fitted by least squares to a quadratic
  polynomial in R (checked monotone over the calibrated range), saved to / loaded from a YAML
  file with units and its origin (``save``, ``load``).
- ``estimate(calibration, V, I)``: R = V / I - R_lead, a causal moving average of
  ``calibration.window`` seconds (``WINDOW``, 100 ms), then the map, clipped to the calibrated
  range. A current at or below ``MIN_CURRENT``, or a V or I that is not finite, is refused.
- ``evaluate(calibration)``: a seeded random sequence of voltage steps (levels and
  durations the calibration never saw, minor loops included), RMS and max error against the
  true displacement, in mm and in % of the stroke, for each noise level.

At 0 V no current flows and R is not measured, so every sequence here keeps a small sense
voltage (``SENSE_VOLTAGE``, 0.3 V: the wire warms by about 1 K). A closed loop that commands
0 V (the controller while cooling) needs that floor, or must hold the last estimate, to sense.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import os
from pathlib import Path

import numpy as np

from ..plant import SingleWire
from ..plant.self_sensing import (  # noqa: F401 (re-exported: the offline API in one place)
    Calibration, DT, estimate, KIND, load, low_pass, MIN_CURRENT, resistance, save, SelfSensor,
    WINDOW)
from ..scenario.rigs import load_rig

SENSE_VOLTAGE = 0.3
"""The lowest voltage of every sequence, V: a current to measure R with (module docstring)."""
DEGREE = 2
"""Degree of the polynomial R -> displacement."""
CALIBRATION_NOISE = 0.01
"""Noise std on V and on I during the calibration sweep, a fraction of the reading."""
NOISE_LEVELS = (0.0, 0.01, 0.03)
"""The noise levels ``evaluate`` reports (std, fraction of the reading of V and of I)."""


@dataclass
class Record:
    """An open-loop run of rig A: what the supply measured and what the wire did."""

    time: np.ndarray
    voltage: np.ndarray
    """The applied voltage, V (true)."""
    current: np.ndarray
    """The true current, A."""
    displacement: np.ndarray
    """The true displacement, m."""
    rising: np.ndarray
    """True where the voltage is not falling (the heating branch)."""

    def measured(self, noise: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """Return (V, I) with Gaussian noise of std ``noise`` times the reading, seeded."""
        rng = np.random.default_rng(seed)
        v = self.voltage * (1.0 + noise * rng.standard_normal(self.voltage.size))
        i = self.current * (1.0 + noise * rng.standard_normal(self.current.size))
        return v, i


def record(rig: SingleWire, voltages: np.ndarray, dt: float = DT) -> Record:
    """Apply a voltage sequence (V, one per sample) to rig A; return the record."""
    n = voltages.size
    current = np.empty(n)
    displacement = np.empty(n)
    for k in range(n):
        displacement[k] = rig.step(float(voltages[k]), dt)
        current[k] = rig.current
    rising = np.concatenate(([True], np.diff(voltages) >= 0.0))
    return Record(np.arange(1, n + 1) * dt, np.asarray(voltages, dtype=float), current,
                  displacement, rising)


def sweep(supply_limit: float, ramp: float = 40.0, cycles: int = 2,
          dt: float = DT) -> np.ndarray:
    """Return the calibration sweep: triangles SENSE_VOLTAGE -> supply_limit -> back, V."""
    up = np.linspace(SENSE_VOLTAGE, supply_limit, round(ramp / dt))
    return np.tile(np.concatenate((up, up[::-1])), cycles)


def steps(supply_limit: float, duration: float = 60.0, seed: int = 1,
          dt: float = DT) -> np.ndarray:
    """Return a seeded random staircase of voltages, V: levels and holds of 1.5 to 5 s."""
    rng = np.random.default_rng(seed)
    pieces = []
    total = 0
    n = round(duration / dt)
    while total < n:
        hold = round(rng.uniform(1.5, 5.0) / dt)
        level = rng.uniform(1.8, supply_limit) if rng.random() < 0.7 else SENSE_VOLTAGE
        pieces.append(np.full(hold, level))
        total += hold
    return np.concatenate(pieces)[:n]


def _rig_a(rig: SingleWire | None) -> SingleWire:
    return SingleWire(load_rig('single_wire')) if rig is None else rig


def calibrate(rig: SingleWire | None = None, noise: float = CALIBRATION_NOISE, seed: int = 0,
              ramp: float = 40.0, cycles: int = 2, degree: int = DEGREE,
              window: float = WINDOW) -> Calibration:
    """
    Calibrate R -> displacement on an open-loop sweep of rig A (a new rig if None).

    The sweep is ``cycles`` triangles of ``ramp`` seconds each way, measured with noise std
    ``noise`` (a fraction of the reading) on V and I, filtered over ``window`` seconds; the
    first triangle's rise is left out (the wire's first heating from its initial state).
    """
    rig = _rig_a(rig)
    run = record(rig, sweep(rig.supply_limit, ramp, cycles))
    lead = rig.params.wire.lead_resistance
    v, i = run.measured(noise, seed)
    bare = Calibration((0.0, -1e-3), 1.0, 2.0, lead, window)  # only to filter with
    r = low_pass(resistance(bare, v, i), bare.samples)
    keep = np.arange(r.size) >= round(ramp / DT)
    # The ends: the median R where the reference sensor reads the wire at rest, contracted.
    d = run.displacement
    span = float(np.max(d[keep]) - np.min(d[keep]))
    high = float(np.median(r[keep & (d <= np.min(d[keep]) + 0.02 * span)]))
    low = float(np.median(r[keep & (d >= np.max(d[keep]) - 0.02 * span)]))
    coefficients = np.polynomial.polynomial.polyfit(r[keep] - high, run.displacement[keep],
                                                    degree)
    fitted = np.polynomial.polynomial.polyval(r - high, coefficients)
    error = fitted - run.displacement

    def rms(mask: np.ndarray) -> float:
        return float(np.sqrt(np.mean(error[mask & keep] ** 2)))

    params = rig.params
    return Calibration(
        coefficients=tuple(float(c) for c in coefficients), resistance_low=low,
        resistance_high=high, lead_resistance=lead, window=window, sample_period=DT,
        residual_heating=rms(run.rising), residual_cooling=rms(~run.rising),
        source={'rig': getattr(params, 'name', 'single_wire'),
                'made_by': 'sma_laguerre_control.experiments.self_sensing.calibrate',
                'sweep': f'{cycles} open-loop triangles {SENSE_VOLTAGE:g} V -> '
                         f'{rig.supply_limit:g} V -> {SENSE_VOLTAGE:g} V, {ramp:g} s each '
                         f'way, at {1 / DT:g} Hz; the first rise left out',
                'noise': f'Gaussian, std {noise:g} x reading on V and on I, seed {seed}',
                'fit': f'least squares, polynomial of degree {degree}, one branch'})


@dataclass(frozen=True)
class Accuracy:
    """The estimate's error against the true displacement at one noise level."""

    noise: float
    """Noise std on V and on I, a fraction of the reading."""
    rms_mm: float
    max_mm: float
    rms_pct: float
    """RMS error, % of the calibrated stroke."""
    max_pct: float


@dataclass
class Evaluation:
    """The evaluation run and the accuracy at each noise level."""

    record: Record
    estimates: dict[float, np.ndarray]
    accuracy: list[Accuracy]


def evaluate(calibration: Calibration, rig: SingleWire | None = None,
             voltages: np.ndarray | None = None, noise_levels: Sequence[float] = NOISE_LEVELS,
             seed: int = 7) -> Evaluation:
    """Return the estimate's accuracy on a sequence the calibration did not see (``steps``)."""
    rig = _rig_a(rig)
    sequence = steps(rig.supply_limit) if voltages is None else np.asarray(voltages, float)
    run = record(rig, sequence)
    stroke = calibration.stroke
    estimates = {}
    accuracy = []
    for k, noise in enumerate(noise_levels):
        v, i = run.measured(noise, seed + k)
        found = estimate(calibration, v, i)
        error = np.abs(found - run.displacement)[calibration.samples:]  # once the window is full
        rms = float(np.sqrt(np.mean(error ** 2)))
        worst = float(np.max(error))
        estimates[noise] = found
        accuracy.append(Accuracy(noise, rms * 1e3, worst * 1e3, 100 * rms / stroke,
                                 100 * worst / stroke))
    return Evaluation(run, estimates, accuracy)


def figure(calibration: Calibration, evaluation: Evaluation,
           path: str | os.PathLike[str]) -> Path:
    """Plot true against estimated displacement over time, and the calibration curve."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    run = evaluation.record
    fig, (top, side) = plt.subplots(1, 2, figsize=(12, 4),
                                    gridspec_kw={'width_ratios': [2.4, 1]})
    top.plot(run.time, run.displacement * 1e3, 'k', lw=1.2, label='true')
    for acc in reversed(evaluation.accuracy):
        top.plot(run.time, evaluation.estimates[acc.noise] * 1e3, lw=0.7,
                 label=f'estimate, noise {100 * acc.noise:g} % (RMS {acc.rms_mm:.3f} mm, '
                       f'max {acc.max_mm:.2f} mm)')
    top.set(xlabel='time (s)', ylabel='displacement (mm)',
            title=f'rig A, open-loop voltage steps; R low-passed over '
                  f'{1e3 * calibration.window:g} ms')
    top.legend(fontsize=7, loc='upper right')
    v, i = run.measured(0.0, 0)
    r = v / i - calibration.lead_resistance
    side.plot(r, run.displacement * 1e3, '.', ms=1, color='0.6', label='evaluation run (true)')
    grid = np.linspace(calibration.resistance_low, calibration.resistance_high, 100)
    side.plot(grid, calibration.displacement(grid) * 1e3, 'C3', lw=1.5,
              label=f'calibration (degree {len(calibration.coefficients) - 1})')
    side.set(xlabel='wire resistance V / I - R_lead (ohm)', ylabel='displacement (mm)',
             title='calibration R -> displacement')
    side.legend(fontsize=7)
    for axis in (top, side):
        axis.grid(alpha=0.3)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


SHIPPED = ('sim', 'self_sensing', 'single_wire.yaml')
"""Where ``main`` writes rig A's calibration in the checkout (the plant node's default)."""


def main() -> None:
    """Calibrate, evaluate, print the accuracy; write the calibration file and the figure."""
    calibration = calibrate()
    evaluation = evaluate(calibration)
    print(f'stroke {1e3 * calibration.stroke:.3f} mm, R {calibration.resistance_low:.3f} to '
          f'{calibration.resistance_high:.3f} ohm, residual heating '
          f'{1e6 * calibration.residual_heating:.1f} um, cooling '
          f'{1e6 * calibration.residual_cooling:.1f} um')
    for acc in evaluation.accuracy:
        print(f'noise {100 * acc.noise:g} %: RMS {acc.rms_mm:.4f} mm ({acc.rms_pct:.2f} %), '
              f'max {acc.max_mm:.4f} mm ({acc.max_pct:.2f} %)')
    root = Path(__file__).resolve().parents[2]
    print(save(calibration, root.joinpath(*SHIPPED)))
    print(figure(calibration, evaluation, root / 'docs' / 'figures' / 'self_sensing.png'))


if __name__ == '__main__':
    main()
