"""A first-order linear test plant, the stand-in for a wire where physics does not matter."""

from __future__ import annotations

from collections.abc import Sequence
import math

import numpy as np
from numpy.typing import NDArray


class FirstOrderPlant:
    """
    ``tau dy/dt = -y + gain u``, integrated exactly for a zero-order-hold input.

    Parameters
    ----------
    gain:
        Static gain, output units per input unit (default 1 mm/V, a 200 um wire's order).
    time_constant:
        tau in seconds (default 1 s, the order of the wire's heating time constant).
    noise_std:
        Standard deviation of additive Gaussian measurement noise (default none).
    seed:
        Seed of the noise generator.
    output:
        The initial output.

    """

    def __init__(self, gain: float = 1e-3, time_constant: float = 1.0,
                 noise_std: float = 0.0, seed: int | None = None, output: float = 0.0) -> None:
        if not math.isfinite(gain):
            raise ValueError(f'gain must be finite, got {gain!r}')
        if not math.isfinite(time_constant) or time_constant <= 0.0:
            raise ValueError(f'time_constant must be finite and > 0, got {time_constant!r}')
        if not math.isfinite(noise_std) or noise_std < 0.0:
            raise ValueError(f'noise_std must be finite and >= 0, got {noise_std!r}')
        self.gain = float(gain)
        self.time_constant = float(time_constant)
        self.noise_std = float(noise_std)
        self._rng = np.random.default_rng(seed)
        self._output = float(output)
        self._dt = math.nan
        self._decay = 0.0

    @property
    def output(self) -> float:
        """Return the true (noise-free) output."""
        return self._output

    def step(self, u: float, dt: float) -> float:
        """Apply u for dt seconds and return the measured output."""
        if not math.isfinite(u):
            raise ValueError(f'input must be finite, got {u!r}')
        if not dt > 0.0:
            raise ValueError(f'dt must be > 0, got {dt!r}')
        if dt != self._dt:
            self._dt = dt
            self._decay = math.exp(-dt / self.time_constant)
        self._output = self._decay * self._output + (1.0 - self._decay) * self.gain * u
        if self.noise_std:
            return self._output + self.noise_std * float(self._rng.standard_normal())
        return self._output


class FirstOrderPlants:
    """
    K independent ``FirstOrderPlant``: a test hand, ``step(commands (K,), dt) -> outputs (K,)``.

    Each joint's plant steps with its own command, in joint order, exactly as it would alone.
    """

    def __init__(self, plants: Sequence[FirstOrderPlant]) -> None:
        if not plants:
            raise ValueError('a hand of plants needs at least one plant')
        self.plants = list(plants)
        self._output = np.zeros(len(self.plants))

    def step(self, u: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
        """Apply each joint's command for dt seconds; return the outputs (a new array)."""
        commands = np.asarray(u, dtype=float).tolist()
        if len(commands) != len(self.plants):
            raise ValueError(f'{len(self.plants)} plants need {len(self.plants)} commands, got '
                             f'{len(commands)}')
        for j, (plant, command) in enumerate(zip(self.plants, commands)):
            self._output[j] = plant.step(command, dt)
        return self._output.copy()
