"""
A hand: K joints' controllers from K ``LoopSettings``, and their offline closed loop.

The batched objects of ``batch`` built from settings, as ``loop.make_model``,
``make_identifier``, ``make_law`` and ``make_front`` build one joint's, and ``JointsLoop``, the
order of operations of ``loop.ClosedLoop.step`` for K joints on one sample clock. The
identifier and controller nodes of a hand run these same objects; joint k of a JointsLoop is,
to the bit, a ClosedLoop with joint k's settings (test_batch_loop.py).

Some settings must be the same for every joint of a hand (``HAND_WIDE``: one model period, one
order, one algorithm and its constants, one horizon: the arrays share their shapes and their
tick); the others may differ per joint: the Laguerre pole (``laguerre_pole`` or
``laguerre_time_constant``), the prior (``static_gain`` or ``initial_weights``), ``gain_sign``,
``voltage_min``, ``voltage_max``, and ``identify``. The sample guard's settings are per joint.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
import math
from typing import cast, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .batch import BatchFront, BatchIdentifier, BatchLaw, BatchModelState, BoolArray, IntArray
from .control import DEFAULT_PHI_MIN, SATURATED
from .loop import LoopResult, LoopSettings, model_pole, prior_weights, sign_constraint
from .model_rate import period_ns, sample_stamp_ns
from .sample_guard import GuardSettings, SampleGuard

FloatArray = NDArray[np.float64]

HAND_WIDE = ('laguerre_order', 'model_period', 'average_output', 'hold_command', 'algorithm',
             'forgetting_factor', 'dead_zone', 'initial_covariance', 'projection',
             'projection_floor', 'static_gain_floor', 'leakage', 'identification_error_bound',
             'model_input', 'prediction_horizon', 'control_weight')
"""The ``LoopSettings`` fields that must be equal across the joints of a hand."""


class JointsPlant(Protocol):
    """Anything with ``step(commands (K,), dt) -> measurements (K,)``."""

    def step(self, u: FloatArray, dt: float) -> FloatArray:
        """Apply each joint's command for dt seconds; return each joint's output."""


def check_hand(settings: Sequence[LoopSettings]) -> None:
    """Refuse an empty hand, or one whose joints differ in a ``HAND_WIDE`` setting."""
    if not settings:
        raise ValueError('a hand needs at least one joint (no settings given)')
    for name in HAND_WIDE:
        values = [getattr(s, name) for s in settings]
        if any(v != values[0] for v in values[1:]):
            raise ValueError(f'{name} must be the same for every joint (a setting of the whole '
                             f'hand), got {values!r}')


def make_batch_model(settings: Sequence[LoopSettings], dt: float) -> BatchModelState:
    """Return the K Laguerre states at the model period that the settings give."""
    check_hand(settings)
    s = settings[0]
    return BatchModelState([model_pole(j, dt) for j in settings], s.laguerre_order,
                           s.model_input, dt, s.model_period, s.average_output)


def make_batch_identifier(settings: Sequence[LoopSettings], dt: float = 1e-3) -> BatchIdentifier:
    """Return the K identifiers the settings give, with each joint's prior and constraint."""
    check_hand(settings)
    s = settings[0]
    c0 = np.stack([prior_weights(j, dt) for j in settings])
    identifier = BatchIdentifier(c0, s.algorithm, s.forgetting_factor, s.dead_zone,
                                 s.initial_covariance)
    identifier.leakage = s.leakage
    bound = s.identification_error_bound
    identifier.error_bound = math.inf if bound is None else bound
    constraints = [sign_constraint(j, dt, c) for j, c in zip(settings, c0)]
    if constraints[0] is not None:
        present = [cast(tuple[FloatArray, FloatArray], c) for c in constraints]
        identifier.constrain(np.stack([n for n, _ in present]), np.stack([f for _, f in present]))
    return identifier


def make_batch_law(settings: Sequence[LoopSettings], model: BatchModelState,
                   phi_min: float = DEFAULT_PHI_MIN) -> BatchLaw:
    """Return the K predictive laws of the settings on the model's Laguerre networks."""
    check_hand(settings)
    s = settings[0]
    return BatchLaw(model.A, model.B, s.prediction_horizon, s.control_weight,
                    [j.voltage_min for j in settings], [j.voltage_max for j in settings],
                    model_input=model.model_input, phi_min=phi_min,
                    gain_sign=[j.gain_sign for j in settings])


def make_batch_front(settings: Sequence[LoopSettings], dt: float,
                     guards: Sequence[GuardSettings | None] | None = None) -> BatchFront:
    """Return the sample guards (one per joint) and the model state of the settings."""
    check_hand(settings)
    if guards is None:
        guards = [None] * len(settings)
    if len(guards) != len(settings):
        raise ValueError(f'{len(settings)} joints need {len(settings)} guard settings, got '
                         f'{len(guards)}')
    return BatchFront(make_batch_model(settings, dt), [SampleGuard(g, dt) for g in guards],
                      settings[0].hold_command)


@dataclass
class JointsResult:
    """
    Signals of a JointsLoop run: ``LoopResult``'s, with a joint axis after the sample axis.

    ``joint(k)`` is joint k's ``LoopResult``.
    """

    time: FloatArray
    """When y_k is measured, (samples,)."""
    reference: FloatArray
    """(samples, K)."""
    output: FloatArray
    """Measured outputs, (samples, K)."""
    command: FloatArray
    """Saturated commands (V), (samples, K)."""
    weights: FloatArray
    """Weights, (samples, K, N)."""
    phi: FloatArray
    """(samples, K)."""
    prediction_error: FloatArray
    """A-priori identification errors, (samples, K)."""
    status: NDArray[np.int64]
    """``LawStatus`` flags, (samples, K)."""
    settings: list[LoopSettings] = field(repr=False)

    def joint(self, k: int) -> LoopResult:
        """Return joint k's signals as a ``LoopResult``."""
        return LoopResult(self.time, self.reference[:, k].copy(), self.output[:, k].copy(),
                          self.command[:, k].copy(), self.weights[:, k].copy(),
                          self.phi[:, k].copy(), self.prediction_error[:, k].copy(),
                          self.status[:, k].copy(), self.settings[k])

    @property
    def saturated_share(self) -> FloatArray:
        """Return each joint's share of samples in which the saturation acted, (K,)."""
        if not self.status.shape[0]:
            return np.zeros(self.status.shape[1])
        return cast(FloatArray, np.mean((self.status & int(SATURATED)) != 0, axis=0))


class JointsLoop:
    """
    The controller side of a hand's loop: K joints on one sample clock, one sample at a time.

    ``step`` is ``loop.ClosedLoop.step`` for every joint at once: the sample guards judge the
    samples and the model states take the last commands (``BatchFront``); at a model tick
    the identifier updates the joints whose period was clean and the law computes the
    commands, else each command is held (``BatchLaw.act``).

    Parameters
    ----------
    settings:
        One ``LoopSettings`` per joint; the ``HAND_WIDE`` fields must be equal.
    dt:
        The sample period, s.
    guards:
        One ``GuardSettings`` per joint (None, or None entries: ``GuardSettings()``).

    """

    def __init__(self, settings: Sequence[LoopSettings], dt: float = 1e-3,
                 guards: Sequence[GuardSettings | None] | None = None) -> None:
        self.settings = list(settings)
        check_hand(self.settings)
        self.dt = float(dt)
        period_ns(dt, 'sample period dt')
        self.k = len(self.settings)
        """The number of joints K."""
        self.front = make_batch_front(self.settings, self.dt, guards)
        self.guards = self.front.guards
        self.model = self.front.model
        self.identifier = make_batch_identifier(self.settings, self.dt)
        self.law = make_batch_law(self.settings, self.model)
        self._command = self.law.safe_output.copy()
        self._command_view: FloatArray = self._command.view()
        self._command_view.setflags(write=False)
        self._identify = np.array([s.identify for s in self.settings], dtype=bool)
        self._mask = np.zeros(self.k, dtype=bool)
        self.samples = 0
        """Samples run so far; sample k is stamped k dt, as the lockstep plant stamps it."""

    @property
    def command(self) -> FloatArray:
        """Return the last commands u_(k-1), (K,), applied over the current sample."""
        return self._command_view

    @property
    def identifier_resets(self) -> IntArray:
        """Return, per joint, the identifier's automatic resets (``ClosedLoop``'s count)."""
        return self.identifier.resets

    @property
    def identify(self) -> BoolArray:
        """Return the joints whose weights are identified (``LoopSettings.identify``)."""
        return self._identify

    def step(self, measurements: FloatArray, references: FloatArray) -> FloatArray:
        """
        Run one sample of every joint; return the commands (K,) to apply over the next one.

        ``measurements`` and ``references`` are numpy arrays of shape (K,). The result is a
        read-only view of ``command``, which the next step overwrites.
        """
        stamp = sample_stamp_ns(self.samples, self.dt)
        self.samples += 1
        action = self.front.observe(stamp, measurements, self._command)
        if self.front.tick:
            mask = self._mask
            np.logical_and(self.front.identify, self._identify, out=mask)
            if np.count_nonzero(mask):
                self.identifier.update(self.model.state, self.model.output, mask)
        self.law.act(action, references, self.model, measurements, self.identifier.weights,
                     self._command, self._command)
        return self._command_view

    def run(self, plant: JointsPlant, references: ArrayLike) -> JointsResult:
        """Run against ``plant`` for one sample per row of ``references`` (samples, K)."""
        ref = np.array(references, dtype=float)
        if ref.ndim != 2 or ref.shape[1] != self.k:
            raise ValueError(f'references must be (samples, {self.k}), got shape {ref.shape}')
        samples = ref.shape[0]
        k, n = self.k, self.identifier.n
        output = np.empty((samples, k))
        command = np.empty((samples, k))
        weights = np.empty((samples, k, n))
        phi = np.empty((samples, k))
        error = np.empty((samples, k))
        status = np.empty((samples, k), dtype=np.int64)
        dt = self.dt
        identifier, law = self.identifier, self.law
        for i in range(samples):
            y = np.asarray(plant.step(self._command_view, dt), dtype=float)
            output[i] = y
            command[i] = self.step(output[i], ref[i])
            weights[i] = identifier.weights
            phi[i] = law.phi
            error[i] = identifier.prediction_error
            status[i] = law.status
        time: FloatArray = np.arange(1, samples + 1) * dt
        return JointsResult(time, ref, output, command, weights, phi, error, status,
                            self.settings)
