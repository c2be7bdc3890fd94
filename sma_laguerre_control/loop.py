"""
The offline closed loop: Laguerre filter, identifier and predictive law against a plant.

No ROS. The nodes run the same three core objects and the same order of operations, split
over processes; the experiments and tests run this loop. One sample k (period dt):

1. ``y_k = plant.step(u_(k-1), dt)``: the plant applies the previous command over the last
   sample (zero-order hold) and is measured at the end of it.
2. ``l_k = A l_(k-1) + B m(u_(k-1))``: the Laguerre state is driven by the applied input in
   model units m (voltage or squared voltage, ``ModelInput``).
3. ``C_k = identifier.update(l_k, y_k)``.
4. ``u_k = law.compute(y_r,k, y_k, l_k, C_k)``, saturated.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .control import PredictiveLaw, SATURATED, status_share
from .identification import DirectionalForgettingRLS, ExponentialForgettingRLS
from .laguerre import LaguerreFilter
from .model_input import ModelInput

FloatArray = NDArray[np.float64]

ALGORITHMS = ('directional', 'exponential')
"""Identification algorithms by name: DF-RLS (the paper's) and exponential forgetting."""


class Plant(Protocol):
    """Anything with ``step(u, dt) -> y``."""

    def step(self, u: float, dt: float) -> float:
        """Apply u for dt seconds and return the output measured at the end."""


@dataclass
class LoopSettings:
    """Controller settings; the defaults are the paper's Table 1 with Hp = 3, r = 0."""

    pole: float = 0.9
    """Laguerre pole a."""
    order: int = 5
    """Number of Laguerre filters N."""
    horizon: int = 3
    """Prediction horizon Hp, samples."""
    control_weight: float = 0.0
    """r of eq. 21."""
    u_min: float = 0.0
    """Lower voltage limit, V."""
    u_max: float = 3.0
    """Upper voltage limit, V."""
    algorithm: str = 'directional'
    """'directional' (DF-RLS) or 'exponential'."""
    forgetting: float = 0.5
    """Forgetting factor lambda (the paper: 0.5 for DF-RLS, 0.99 for exponential)."""
    dead_zone: float = 1e-3
    """DF-RLS dead zone eta."""
    p0: float = 1e5
    """P(0) = p0 I."""
    c0: ArrayLike | None = None
    """Initial weights (None: the identifier's documented default)."""
    model_input: str = ModelInput.VOLTAGE.value
    """'voltage' or 'squared'."""
    identify: bool = True
    """False freezes the weights at c0 (a fixed, possibly wrong, model)."""


def make_identifier(settings: LoopSettings) -> DirectionalForgettingRLS | ExponentialForgettingRLS:
    """Return the identifier that ``settings`` names."""
    if settings.algorithm == 'directional':
        return DirectionalForgettingRLS(settings.order, settings.forgetting, settings.dead_zone,
                                        settings.p0, settings.c0)
    if settings.algorithm == 'exponential':
        return ExponentialForgettingRLS(settings.order, settings.forgetting, settings.p0,
                                        settings.c0)
    raise ValueError(f'algorithm must be one of {ALGORITHMS}, got {settings.algorithm!r}')


@dataclass
class LoopResult:
    """Signals of a closed-loop run, one row per sample k, measured at time (k + 1) dt."""

    time: FloatArray
    reference: FloatArray
    output: FloatArray
    """Measured output y_k."""
    command: FloatArray
    """Saturated command u_k (V)."""
    weights: FloatArray
    """Weights C_k, shape (samples, N)."""
    phi: FloatArray
    prediction_error: FloatArray
    """A-priori identification error y_k - l_k^T C_(k-1)."""
    status: NDArray[np.int64]
    """``LawStatus`` flags of each sample."""
    settings: LoopSettings = field(repr=False)

    @property
    def saturated_share(self) -> float:
        """Return the share of samples in which the saturation acted."""
        return status_share(self.status, SATURATED)


class ClosedLoop:
    """
    The controller side of the loop: filter, identifier and law, one sample at a time.

    Parameters
    ----------
    settings:
        The controller settings.
    dt:
        The sample period, s (the paper: 1 ms).

    """

    def __init__(self, settings: LoopSettings | None = None, dt: float = 1e-3) -> None:
        self.settings = settings or LoopSettings()
        if not dt > 0.0:
            raise ValueError(f'sample period dt must be > 0, got {dt!r}')
        self.dt = float(dt)
        s = self.settings
        self.model_input = ModelInput.parse(s.model_input)
        self.filter = LaguerreFilter(s.pole, s.order)
        self.identifier = make_identifier(s)
        self.law = PredictiveLaw(self.filter.A, self.filter.B, s.horizon, s.control_weight,
                                 s.u_min, s.u_max, model_input=self.model_input)
        self.command = self.law.safe_output
        """The last command u_(k-1), applied over the current sample."""
        self.identifier_resets = 0
        """Times the identifier overflowed and was reset (exponential forgetting only)."""

    def step(self, measurement: float, reference: float) -> float:
        """Run one sample: drive the filter with the last command, identify, compute u_k."""
        state = self.filter.advance(self.model_input.to_model(self.command))
        if self.settings.identify and self.identifier.update_or_reset(state, measurement):
            self.identifier_resets += 1  # P overflowed (exponential forgetting): afresh
        self.command = self.law.compute(reference, measurement, state, self.identifier.weights)
        return self.command

    def run(self, plant: Plant, reference: ArrayLike) -> LoopResult:
        """Run the loop against ``plant`` for one sample per entry of ``reference``."""
        ref = np.asarray(reference, dtype=float).reshape(-1)
        samples = ref.shape[0]
        n = self.settings.order
        output = np.empty(samples)
        command = np.empty(samples)
        weights = np.empty((samples, n))
        phi = np.empty(samples)
        error = np.empty(samples)
        status = np.empty(samples, dtype=np.int64)
        dt = self.dt
        for k in range(samples):
            y = plant.step(self.command, dt)
            output[k] = y
            command[k] = self.step(y, ref[k])
            weights[k] = self.identifier.weights
            phi[k] = self.law.phi
            error[k] = self.identifier.prediction_error
            status[k] = self.law.status
        time = np.arange(1, samples + 1) * dt
        return LoopResult(time, ref, output, command, weights, phi, error, status, self.settings)
