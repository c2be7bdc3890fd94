"""A displacement sensor apart from the physics: noise, quantisation and bias."""

from __future__ import annotations

import math

import numpy as np

from .actuator import Actuator


class Sensor:
    """
    Measure a true displacement: ``round((x + bias + noise) / resolution) * resolution``.

    The truth stays with the rig; the sensor only adds what a laser triangulation sensor adds.

    Parameters
    ----------
    noise_std:
        Standard deviation of Gaussian noise, m (seeded).
    resolution:
        Quantisation step, m (0: none).
    bias:
        A constant offset, m.
    seed:
        Seed of the noise.

    """

    def __init__(self, noise_std: float = 0.0, resolution: float = 0.0, bias: float = 0.0,
                 seed: int | None = None) -> None:
        for name, value in (('noise_std', noise_std), ('resolution', resolution)):
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f'sensor {name} must be finite and >= 0, got {value!r}')
        if not math.isfinite(bias):
            raise ValueError(f'sensor bias must be finite, got {bias!r}')
        self.noise_std = float(noise_std)
        self.resolution = float(resolution)
        self.bias = float(bias)
        self._rng = np.random.default_rng(seed)
        self._block = np.empty(0)
        self._next = 0

    def _noise(self) -> float:
        # Draw noise in blocks: one generator call per 4096 samples, not one per sample.
        if self._next >= self._block.shape[0]:
            self._block = self._rng.standard_normal(4096) * self.noise_std
            self._next = 0
        value = float(self._block[self._next])
        self._next += 1
        return value

    def measure(self, displacement: float) -> float:
        """Return the measured value of a true displacement (m)."""
        value = displacement + self.bias
        if self.noise_std:
            value += self._noise()
        if self.resolution:
            value = round(value / self.resolution) * self.resolution
        return value


class MeasuredPlant:
    """
    A rig seen through its sensor: ``step(u, dt)`` returns the measurement.

    This is what a controller sees (the offline loop and the experiments use it); the true
    displacement stays available as ``rig.displacement``. The command goes through the rig's
    ``split`` (a two-wire rig gets it split by sign, as the antagonistic_split node does).
    """

    def __init__(self, rig: Actuator, sensor: Sensor) -> None:
        self.rig = rig
        self.sensor = sensor

    def step(self, u: float, dt: float) -> float:
        """Apply u for dt seconds and return the measured output."""
        rig = self.rig
        return self.sensor.measure(rig.apply(rig.split(u), dt))
