"""
Self-sensing: the wire's resistance R = V / I - R_lead as a displacement sensor (numpy only).

A ``Calibration`` maps R (ohm) to the displacement (m): a polynomial fitted on an open-loop
sweep (``experiments.self_sensing.calibrate``, which says why one map serves heating and
cooling), stored as YAML with units and its origin (``save``, ``load``; the shipped one of
rig A is sim/self_sensing/single_wire.yaml). ``estimate`` runs it over whole arrays (offline);
``SelfSensor`` runs it sample by sample (the plant node, 1 kHz: no allocation per sample).

Both low-pass R by a causal moving average of ``window`` seconds and clip the map to the
calibrated range. At 0 V no current flows and R says nothing: ``estimate`` refuses a current
at or below ``MIN_CURRENT``; ``SelfSensor`` reports R as NaN and holds the last estimate
(*decision*: the estimate of a wire that is not driven is the last one it had, which is
wrong while it cools; a sense voltage, e.g. 0.3 V, keeps it measured).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

DT = 1e-3
"""Sample period of V, I and the displacement, s (the rigs' 1 kHz)."""
WINDOW = 0.1
"""The moving average on R, s (100 samples at 1 kHz: a 50 ms lag, noise / 10)."""
MIN_CURRENT = 1e-4
"""At or below this current, A, R = V / I says nothing: ``estimate`` refuses it."""
KIND = 'wire_resistance_calibration'


@dataclass(frozen=True)
class Calibration:
    """A map from the wire's resistance (ohm) to the displacement (m), and where it came from."""

    coefficients: tuple[float, ...]
    """Polynomial in (R - resistance_high) / ohm, ascending powers, m."""
    resistance_low: float
    """The lowest resistance of the calibration (contracted), ohm."""
    resistance_high: float
    """The highest (at rest, martensite), ohm."""
    lead_resistance: float
    """Resistance in series outside the wire, subtracted from V / I, ohm."""
    window: float = WINDOW
    """The moving average on R, s."""
    sample_period: float = DT
    """The sample period the window is counted in, s."""
    residual_heating: float = math.nan
    """RMS residual of the fit on the sweep's rising half, m."""
    residual_cooling: float = math.nan
    """RMS residual on the falling half, m."""
    source: dict[str, Any] = field(default_factory=dict)
    """How it was made: rig, sweep, noise, seed."""

    def __post_init__(self) -> None:
        """Refuse a calibration that is not a monotone map over a range of resistances."""
        if not 0.0 < self.resistance_low < self.resistance_high < math.inf:
            raise ValueError('need 0 < resistance_low < resistance_high, got '
                             f'{self.resistance_low!r}, {self.resistance_high!r}')
        if not self.coefficients or not all(math.isfinite(c) for c in self.coefficients):
            raise ValueError(f'coefficients must be finite numbers, got {self.coefficients!r}')
        if not 0.0 < self.sample_period <= self.window < math.inf:
            raise ValueError('need 0 < sample_period <= window, got '
                             f'{self.sample_period!r}, {self.window!r}')
        r = np.linspace(self.resistance_low, self.resistance_high, 200)
        if np.any(np.diff(self.displacement(r)) > 1e-9):
            raise ValueError('the calibration is not monotone: the displacement must fall as '
                             'the resistance rises over the calibrated range')

    @property
    def samples(self) -> int:
        """Return the moving average's length in samples."""
        return max(1, round(self.window / self.sample_period))

    def displacement(self, resistance: np.ndarray) -> np.ndarray:
        """Return the map at each wire resistance (ohm), in m, clipped to the range."""
        r = np.clip(resistance, self.resistance_low, self.resistance_high)
        return np.polynomial.polynomial.polyval(r - self.resistance_high,
                                                np.asarray(self.coefficients))

    @property
    def stroke(self) -> float:
        """Return the calibrated stroke, m (displacement at R low less at R high)."""
        ends = self.displacement(np.array([self.resistance_low, self.resistance_high]))
        return float(ends[0] - ends[1])


def save(calibration: Calibration, path: str | os.PathLike[str]) -> Path:
    """Write a calibration to a YAML file, every value with its unit; return the path."""
    import yaml
    c = asdict(calibration)
    document = {
        'kind': KIND,
        'description': 'wire resistance R = V / I - R_lead (ohm) -> displacement (m), '
                       'd = sum c_k (R - resistance_high)^k, clipped to the range',
        'coefficients': {'value': [float(v) for v in c['coefficients']],
                         'unit': 'm/ohm^k, k = 0, 1, ...'},
        **{name: {'value': float(c[name]), 'unit': unit} for name, unit in (
            ('resistance_low', 'ohm'), ('resistance_high', 'ohm'), ('lead_resistance', 'ohm'),
            ('window', 's'), ('sample_period', 's'), ('residual_heating', 'm'),
            ('residual_cooling', 'm'))},
        'source': c['source'],
    }
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(yaml.safe_dump(document, sort_keys=False))
    return out


def load(path: str | os.PathLike[str]) -> Calibration:
    """Read a calibration written by ``save``; refuse another kind of file (ValueError)."""
    import yaml
    document = yaml.safe_load(Path(path).read_text())
    if not isinstance(document, dict) or document.get('kind') != KIND:
        raise ValueError(f'{path}: not a {KIND} file')
    units = {'resistance_low': 'ohm', 'resistance_high': 'ohm', 'lead_resistance': 'ohm',
             'window': 's', 'sample_period': 's', 'residual_heating': 'm',
             'residual_cooling': 'm'}
    values: dict[str, Any] = {}
    for name, unit in units.items():
        entry = document[name]
        if entry.get('unit') != unit:
            raise ValueError(f'{path}: {name} must be in {unit}, got {entry.get("unit")!r}')
        values[name] = float(entry['value'])
    return Calibration(coefficients=tuple(float(v) for v in document['coefficients']['value']),
                       source=dict(document.get('source') or {}), **values)


def resistance(calibration: Calibration, voltage: Sequence[float] | np.ndarray,
               current: Sequence[float] | np.ndarray) -> np.ndarray:
    """Return the wire resistance V / I - R_lead (ohm) of each sample, unfiltered."""
    v = np.asarray(voltage, dtype=float)
    i = np.asarray(current, dtype=float)
    if v.shape != i.shape or v.ndim != 1 or v.size == 0:
        raise ValueError(f'voltage and current must be 1-D of one length, got {v.shape}, '
                         f'{i.shape}')
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(i))):
        raise ValueError('voltage and current must be finite numbers (found nan or inf)')
    low = np.flatnonzero(i <= MIN_CURRENT)
    if low.size:
        raise ValueError(f'current at or below {MIN_CURRENT:g} A at sample {low[0]}: '
                         'R = V / I is not measured there (keep a sense voltage)')
    return v / i - calibration.lead_resistance


def low_pass(values: np.ndarray, samples: int) -> np.ndarray:
    """Return the causal moving average over ``samples`` (fewer at the start)."""
    sums = np.cumsum(np.concatenate(([0.0], values)))
    index = np.arange(1, values.size + 1)
    start = np.maximum(index - samples, 0)
    return np.asarray((sums[index] - sums[start]) / (index - start))


def estimate(calibration: Calibration, voltage: Sequence[float] | np.ndarray,
             current: Sequence[float] | np.ndarray) -> np.ndarray:
    """Return the displacement (m) estimated from measured V (V) and I (A), sample by sample."""
    r = resistance(calibration, voltage, current)
    return calibration.displacement(low_pass(r, calibration.samples))


class SelfSensor:
    """
    The estimate sample by sample: R, its moving average, the map (see the module docstring).

    The moving average is a running sum over a ring of the last ``calibration.samples``
    resistances (renewed from the ring every ``RESUM`` samples, so that rounding does not
    accumulate); until the ring is full it averages the samples so far, as ``low_pass`` does.
    """

    RESUM = 10_000

    def __init__(self, calibration: Calibration) -> None:
        self.calibration = calibration
        self._ring = [0.0] * calibration.samples
        self._coefficients = tuple(calibration.coefficients)
        self._next = 0
        self._count = 0
        self._sum = 0.0
        self._since = 0
        self.resistance = math.nan
        """R of the last sample, ohm (NaN: not measured)."""
        self.displacement = math.nan
        """The estimate, m (NaN until a first measured sample; then held while not measured)."""

    def update(self, voltage: float, current: float) -> float:
        """Take one sample's V (V) and I (A); return the displacement estimate, m."""
        if not (current > MIN_CURRENT and math.isfinite(voltage) and math.isfinite(current)):
            self.resistance = math.nan
            return self.displacement
        cal = self.calibration
        r = voltage / current - cal.lead_resistance
        self.resistance = r
        ring = self._ring
        if self._count == len(ring):
            self._sum -= ring[self._next]
        else:
            self._count += 1
        ring[self._next] = r
        self._sum += r
        self._next = (self._next + 1) % len(ring)
        self._since += 1
        if self._since >= self.RESUM:
            self._since = 0
            self._sum = math.fsum(ring[:self._count] if self._count < len(ring) else ring)
        mean = self._sum / self._count
        if mean < cal.resistance_low:
            mean = cal.resistance_low
        elif mean > cal.resistance_high:
            mean = cal.resistance_high
        x = mean - cal.resistance_high
        value = 0.0
        for c in reversed(self._coefficients):  # Horner
            value = value * x + c
        self.displacement = value
        return value
