"""
The offline closed loop: Laguerre model, identifier and predictive law against a plant.

No ROS. The nodes run the same core objects (``make_model``, ``make_identifier``,
``make_law``) and the same order of operations, split over processes; the experiments and tests
run this loop. One sample k (period dt, stamped k dt):

1. ``y_k = plant.step(u_(k-1), dt)``: the plant applies the previous command over the last
   sample (zero-order hold) and is measured at the end of it.
2. The model state takes the applied input in model units m (voltage or squared voltage,
   ``ModelInput``). At a model tick (every sample in the paper profile, every model period in
   the robust one, ``model_rate``) it advances ``l = A l + B mean(m)`` over the period, and
3. ``C = identifier.update(l, y_k)`` (projected onto the plant's side of Phi if asked), and
4. ``u_k = law.compute(y_r,k, y_k, l, C)``, saturated; between ticks ``u_k = u_(k-1)`` (or,
   with ``hold_command`` off, the law again with the latest measurement).

With the paper profile this is, to the bit, ``l_k = A l_(k-1) + B m(u_(k-1))``,
``C_k = update(l_k, y_k)``, ``u_k = law(y_r, y_k, l_k, C_k)`` at every sample.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math
from typing import Any, cast, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .control import DEFAULT_PHI_MIN, horizon_matrices, PredictiveLaw, SATURATED, status_share
from .identification import (
    default_weights, DirectionalForgettingRLS, ExponentialForgettingRLS, static_gain_weights)
from .laguerre import laguerre_matrices, LaguerreFilter
from .model_input import ModelInput
from .model_rate import ModelState, period_ns, sample_stamp_ns, samples_per_tick
from .sample_guard import BAD, FAULT, GuardSettings, SampleGuard

FloatArray = NDArray[np.float64]

ALGORITHMS = ('directional', 'exponential')
"""Identification algorithms by name: DF-RLS (the paper's) and exponential forgetting."""


class Plant(Protocol):
    """Anything with ``step(u, dt) -> y``."""

    def step(self, u: float, dt: float) -> float:
        """Apply u for dt seconds and return the output measured at the end."""


@dataclass
class LoopSettings:
    """
    Controller settings. The defaults are the robust profile; ``profile('paper')`` is Table 1.

    Every field but ``identify`` is a parameter of the nodes too, under the same name (docs/
    parameters.md); the defaults here are the only ones (the nodes, config/ and the docs take
    theirs from here). Exactly one of ``laguerre_pole`` and ``laguerre_time_constant`` gives the
    Laguerre pole, and at most one of ``initial_weights`` and ``static_gain`` the initial
    weights. The rig-dependent defaults (``laguerre_time_constant``,
    ``model_period``, ``static_gain``) are what ``tune`` recommends for rig A; ``tune`` gives
    them for another rig.
    """

    laguerre_pole: float | None = None
    """Laguerre pole a at the model period (the paper: 0.9); None: from the time constant."""
    laguerre_time_constant: float | None = 5.0
    """The pole as a time constant tau, s: a = exp(-T_model / tau); None: ``laguerre_pole``."""
    laguerre_order: int = 5
    """Number of Laguerre filters N."""
    model_period: float | None = 0.01
    """Period of the Laguerre model, identifier and law, s (None: the sample period, the paper)."""
    average_output: bool = True
    """At a model tick, use the mean measurement over the model period (else the last one)."""
    hold_command: bool = True
    """Compute the command at model ticks only and hold it in between; False: at every sample,
    from the latest measurement and the state of the last tick (measured: more chatter)."""
    prediction_horizon: int = 3
    """Prediction horizon Hp, in model periods."""
    control_weight: float = 0.0
    """r of eq. 21."""
    voltage_min: float = 0.0
    """Lower voltage limit, V."""
    voltage_max: float = 3.0
    """Upper voltage limit, V."""
    algorithm: str = 'directional'
    """'directional' (DF-RLS) or 'exponential'."""
    forgetting_factor: float = 0.5
    """Forgetting factor lambda (the paper: 0.5 for DF-RLS, 0.99 for exponential)."""
    dead_zone: float = 1e-3
    """DF-RLS dead zone eta."""
    initial_covariance: float = 1e5
    """P(0) = p0 I."""
    initial_weights: ArrayLike | None = None
    """Initial weights (None: static_gain, else the identifier's documented default)."""
    static_gain: float | None = 1.4e-3
    """Prior static gain of the initial model, output per model input (m/V); None: c0."""
    projection: str = 'covariance'
    """'covariance': keep the model's gains on the plant's side (see sign_constraint); 'none'."""
    projection_floor: float = 0.01
    """The projection's floor on gain_sign * Phi, as a fraction of Phi of the initial weights."""
    static_gain_floor: float | None = 0.1
    """The projection's floor on gain_sign * the model's static gain, as a fraction of that of
    the initial weights (None: no floor on the static gain)."""
    leakage: float = 1e-3
    """sigma: each identifier update pulls the weights towards the initial ones by this share."""
    gain_sign: float = 1.0
    """Expected sign of the plant gain (condition 45): +1, more voltage gives more output."""
    model_input: str = ModelInput.VOLTAGE.value
    """'voltage' or 'squared'."""
    identify: bool = True
    """False freezes the weights at c0 (a fixed, possibly wrong, model)."""
    identification_error_bound: float | None = 0.01
    """A-priori identification errors beyond this, m, never reach P and C (twice rig A's
    stroke: a model that far off, or such a sample, is not one to learn from); None: off (the
    paper: its loop at 1 kHz has a-priori errors beyond 1 cm while it learns)."""


PROFILES: dict[str, dict[str, Any]] = {
    'paper': {'laguerre_pole': 0.9, 'laguerre_time_constant': None, 'model_period': None,
              'average_output': False, 'static_gain': None, 'projection': 'none',
              'leakage': 0.0, 'identification_error_bound': None},
    'robust': {},
}
"""
The two profiles, as changes to the ``LoopSettings`` defaults (which are the robust profile).

``paper``: the article literally (Table 1: a = 0.9 at the 1 kHz sample rate, c0 = 1e-3 in its
first weight, no projection, no leakage). ``robust``: the Laguerre model at a 10 ms period
(measurements averaged over it) with its pole from the plant's time constant, initial weights
of the plant's static gain, a little leakage towards them, and the estimate projected so that
the model's gains keep the plant's sign. Why each measure is there and what it costs: docs/
controller.md, "Profiles", and docs/results.md, "Robustness".
"""
PROJECTIONS = ('none', 'covariance')


def profile(name: str, **overrides: Any) -> LoopSettings:
    """Return the settings of the profile ``name`` ('paper', 'robust'), some fields changed."""
    if name not in PROFILES:
        raise ValueError(f'profile must be one of {", ".join(PROFILES)}, got {name!r}')
    return replace(LoopSettings(), **{**PROFILES[name], **overrides})


def model_pole(settings: LoopSettings, dt: float) -> float:
    """Return the Laguerre pole a at the model period (from ``pole`` or its time constant)."""
    if (settings.laguerre_pole is None) == (settings.laguerre_time_constant is None):
        raise ValueError('give exactly one of laguerre_pole and laguerre_time_constant, got '
                         f'{settings.laguerre_pole!r} and {settings.laguerre_time_constant!r}')
    if settings.laguerre_pole is not None:
        return float(settings.laguerre_pole)
    tau = cast(float, settings.laguerre_time_constant)  # not None: checked above
    if not math.isfinite(tau) or tau <= 0.0:
        raise ValueError(f'pole time constant must be a finite time > 0 s, got {tau!r}')
    period = samples_per_tick(dt, settings.model_period) * dt
    return math.exp(-period / tau)


def prior_weights(settings: LoopSettings, dt: float) -> FloatArray:
    """Return the initial weights the settings give (static gain, c0, or the default c0)."""
    if settings.initial_weights is not None and settings.static_gain is not None:
        raise ValueError('give at most one of initial_weights and static_gain')
    if settings.static_gain is not None:
        return static_gain_weights(settings.static_gain, model_pole(settings, dt),
                                   settings.laguerre_order)
    if settings.initial_weights is None:
        return default_weights(settings.laguerre_order)
    weights = np.array(settings.initial_weights, dtype=float).reshape(-1)
    if weights.shape != (settings.laguerre_order,) or not np.all(np.isfinite(weights)):
        raise ValueError(f'initial_weights (c0) must be {settings.laguerre_order} finite numbers, '
                         f'one per Laguerre weight, got {weights.tolist()!r}')
    return weights


def _check_gain_sign(value: float) -> None:
    if value not in (1.0, -1.0):
        raise ValueError(f'gain_sign must be +1 or -1 (the sign of the plant gain), got {value!r}')


def sign_constraint(settings: LoopSettings, dt: float,
                    weights: ArrayLike) -> tuple[FloatArray, FloatArray] | None:
    """
    Return (normals, floors) of the projection the settings ask for, or None.

    Two half-spaces, for the identifier's ``constrain``: ``gain_sign * Phi(C) >= floor_1`` with
    Phi = C . S B the law's gain at the horizon (eq. 18), and ``gain_sign * G(C) >= floor_2``
    with G = C . (I - A)^-1 B the model's static gain. The floors are ``projection_floor`` and
    ``static_gain_floor`` times the values of the initial weights. Condition 45 needs the first;
    the paper notes that the static gain must have the plant's sign too, and without the second
    a model of rig B drifted to a static gain 40 times the plant's and then of the wrong sign,
    with Phi held up by the first (test_loop.py reproduces it). With one weight the two are
    the same constraint, and the tighter floor is kept. Refuses initial weights whose gains
    have the wrong sign: the projection would hold the estimate on the wrong side.
    """
    if settings.projection not in PROJECTIONS:
        raise ValueError(f'projection must be one of {", ".join(PROJECTIONS)}, '
                         f'got {settings.projection!r}')
    if settings.projection == 'none':
        return None
    fractions = [settings.projection_floor]
    if settings.static_gain_floor is not None:
        fractions.append(settings.static_gain_floor)
    for fraction in fractions:
        # a floor of 0 would let rounding leave Phi a few ulps on the wrong side
        if not math.isfinite(fraction) or not 0.0 < fraction <= 1.0:
            raise ValueError(f'projection floors must lie in (0, 1], got {fraction!r}')
    _check_gain_sign(settings.gain_sign)
    a_matrix, b_vector = laguerre_matrices(model_pole(settings, dt), settings.laguerre_order)
    sb, _ = horizon_matrices(a_matrix, b_vector, settings.prediction_horizon)
    static = np.linalg.solve(np.eye(settings.laguerre_order) - a_matrix, b_vector)
    normals = settings.gain_sign * np.vstack([sb, static])[:len(fractions)]
    priors = normals @ np.asarray(weights, dtype=float)
    for name, prior in zip(('Phi', 'static gain'), priors):
        if not prior > 0.0:
            raise ValueError(
                f'the initial weights give a model {name} of {settings.gain_sign * prior:g}, '
                f'not of the plant gain sign {settings.gain_sign:+g}: the projection needs a '
                'prior on the right side')
    floors = np.asarray(fractions) * priors
    if settings.laguerre_order == 1 and len(fractions) == 2:  # parallel: one constraint
        return normals[:1], np.array([max(fractions) * priors[0]])
    return normals, floors


def sign_shares(settings: LoopSettings, dt: float, weights: ArrayLike
                ) -> tuple[FloatArray, FloatArray | None, tuple[float, ...]]:
    """
    Return the sign condition (45) of weights: (phi, static gain, floors), shares of the prior's.

    The two half-spaces of ``sign_constraint`` (gain_sign Phi and gain_sign times the static
    gain, from the run's Laguerre model and horizon), taken whatever the profile's projection,
    at each row of ``weights``, as shares of their values at the profile's initial weights, so
    that 1 is the prior model and 0 the edge; the static gain's is None with one weight (the
    same constraint). ``floors``: the projection's, as the same shares, when the settings
    project (else empty). Raises ValueError for settings whose initial weights are on the
    wrong side (``sign_constraint`` refuses them).
    """
    prior = prior_weights(settings, dt)
    constraint = sign_constraint(replace(settings, projection='covariance'), dt, prior)
    assert constraint is not None  # 'covariance' projects
    normals, floors = constraint
    at_prior = normals @ prior
    margins = np.atleast_2d(np.asarray(weights, dtype=float)) @ normals.T / at_prior
    return (margins[:, 0], margins[:, 1] if normals.shape[0] > 1 else None,
            tuple(float(f) for f in floors / at_prior) if settings.projection != 'none' else ())


def make_identifier(settings: LoopSettings,
                    dt: float = 1e-3) -> DirectionalForgettingRLS | ExponentialForgettingRLS:
    """Return the identifier that ``settings`` names, with its prior and constraint."""
    c0 = prior_weights(settings, dt)
    if settings.algorithm == 'directional':
        identifier: DirectionalForgettingRLS | ExponentialForgettingRLS = (
            DirectionalForgettingRLS(settings.laguerre_order, settings.forgetting_factor,
                                     settings.dead_zone, settings.initial_covariance, c0))
    elif settings.algorithm == 'exponential':
        identifier = ExponentialForgettingRLS(settings.laguerre_order, settings.forgetting_factor,
                                              settings.initial_covariance, c0)
    else:
        raise ValueError(f'algorithm must be one of {ALGORITHMS}, got {settings.algorithm!r}')
    identifier.leakage = settings.leakage
    bound = settings.identification_error_bound
    identifier.error_bound = math.inf if bound is None else bound
    constraint = sign_constraint(settings, dt, identifier.weights)
    if constraint is not None:
        identifier.constrain(*constraint)
    return identifier


def make_model(settings: LoopSettings, dt: float) -> ModelState:
    """Return the Laguerre state at the model period that ``settings`` give."""
    laguerre = LaguerreFilter(model_pole(settings, dt), settings.laguerre_order)
    return ModelState(laguerre, settings.model_input, dt, settings.model_period,
                      settings.average_output)


def make_law(settings: LoopSettings, model: ModelState,
             phi_min: float = DEFAULT_PHI_MIN) -> PredictiveLaw:
    """Return the predictive law of ``settings`` on the model's Laguerre network."""
    return PredictiveLaw(model.filter.A, model.filter.B, settings.prediction_horizon,
                         settings.control_weight, settings.voltage_min, settings.voltage_max,
                         model_input=model.model_input, phi_min=phi_min,
                         gain_sign=settings.gain_sign)


RETUNABLE: dict[str, tuple[str, str]] = {
    'prediction_horizon': ('law', 'horizon'),
    'control_weight': ('law', 'r'),
    'forgetting_factor': ('identifier', 'forgetting'),
    'leakage': ('identifier', 'leakage'),
    'dead_zone': ('identifier', 'dead_zone'),
}
"""
The settings that may change while the loop runs: {name: (object, attribute)}.

The names are the ``LoopSettings`` fields, which are the ROS parameter names; the core
objects keep the paper's symbols (``PredictiveLaw.horizon`` is Hp, ``r`` the control weight;
the identifier's ``forgetting`` is lambda, ``leakage`` sigma, ``dead_zone`` eta). This is the
one map between the two at run time: the object is ``'law'`` (``make_law``) or
``'identifier'`` (``make_identifier``; ``dead_zone``: DF-RLS only), and setting the attribute
applies the new value from the next sample on.
"""


AT_TICK = 0
"""SampleFront.observe: the law computes from the model output of the tick."""
LATEST = 1
"""The law computes from the latest measurement, between ticks (``hold_command`` off)."""
HOLD = 2
"""The command is held."""
SAFE = 3
"""A sensor fault: the safe command."""


class SampleFront:
    """
    What each sample does before the identifier and the law, in one place.

    The offline loop, the identifier node and the controller node run this same object on the
    same samples: the sample guard judges (y, u) (``sample_guard``), the model state takes the
    values to use, and ``observe`` returns what the law does with the sample (AT_TICK, LATEST,
    HOLD, SAFE); ``identify`` says whether the identifier updates on it (a model tick whose
    period held no bad sample).
    """

    def __init__(self, model: ModelState, guard: SampleGuard, hold_command: bool) -> None:
        self.model = model
        self.guard = guard
        self._between = HOLD if hold_command else LATEST
        self.identify = False
        self.status = 0

    def observe(self, stamp_ns: int, measurement: float, applied: float) -> int:
        """Take one sample (stamp, y m, u V applied over the period before it)."""
        guard = self.guard
        status = guard.check(measurement, applied)
        self.status = status
        tick = self.model.observe(stamp_ns, guard.applied, guard.measurement)
        self.identify = tick and guard.clean_period
        if tick:
            guard.tick()
        if status == FAULT:
            return SAFE
        if status == BAD:
            return HOLD
        return AT_TICK if tick else self._between


def act(action: int, law: PredictiveLaw, reference: float, model: ModelState,
        measurement: float, weights: FloatArray, held: float) -> float:
    """
    Return the command of a sample, given what ``SampleFront.observe`` said the law does.

    AT_TICK: the law on the tick's model output; LATEST: on the latest measurement; SAFE: the
    safe command; HOLD: ``held``, the command in force. The offline loop and the controller
    node both call this.
    """
    if action == AT_TICK:
        return law.compute(reference, model.output, model.state, weights)
    if action == LATEST:
        return law.compute(reference, measurement, model.state, weights)
    if action == SAFE:
        return law.safe_output
    return held


def make_front(settings: LoopSettings, dt: float,
               guard: GuardSettings | None = None) -> SampleFront:
    """Return the guard and the model state of ``settings`` (the nodes' and the loop's)."""
    return SampleFront(make_model(settings, dt), SampleGuard(guard, dt), settings.hold_command)


@dataclass
class LoopResult:
    """
    Signals of a closed-loop run, one row per sample k, measured at time (k + 1) dt.

    ``time`` is when y_k is measured, the end of the period over which u_(k-1) was applied;
    the model state stamps sample k as k dt, as the lockstep plant does (sample 0 is the rig at
    rest there).
    """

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
    The controller side of the loop: model state, identifier and law, one sample at a time.

    Parameters
    ----------
    settings:
        The controller settings (default: the robust profile).
    dt:
        The sample period, s (the paper: 1 ms).
    guard:
        The sample guard's bounds (default: ``GuardSettings()``, rig A's).

    """

    def __init__(self, settings: LoopSettings | None = None, dt: float = 1e-3,
                 guard: GuardSettings | None = None) -> None:
        self.settings = settings or LoopSettings()
        self.dt = float(dt)
        period_ns(dt, 'sample period dt')  # refuses what is not a positive finite time
        s = self.settings
        self.front = make_front(s, self.dt, guard)
        self.guard = self.front.guard
        self.model = self.front.model
        self.filter = self.model.filter
        self.model_input = self.model.model_input
        self.identifier = make_identifier(s, self.dt)
        self.law = make_law(s, self.model)
        self.command = self.law.safe_output
        """The last command u_(k-1), applied over the current sample."""
        self.samples = 0
        """Samples run so far; sample k is stamped k dt, as the lockstep plant stamps it."""
        self.identifier_resets = 0
        """Times the identifier overflowed and was reset (exponential forgetting only)."""

    def step(self, measurement: float, reference: float) -> float:
        """
        Run one sample; return the command to apply over the next one.

        The sample guard judges the sample and the model state takes the last command (the
        input applied over this sample), ``SampleFront``; at a model tick the identifier
        updates and the law computes u_k, else the command is held.
        """
        stamp = sample_stamp_ns(self.samples, self.dt)  # as the lockstep plant stamps it
        self.samples += 1
        model = self.model
        action = self.front.observe(stamp, measurement, self.command)
        if self.front.identify and self.settings.identify:
            if self.identifier.update_or_reset(model.state, model.output):
                self.identifier_resets += 1  # P overflowed, or the model predicts nothing
        self.command = act(action, self.law, reference, model, measurement,
                           self.identifier.weights, self.command)
        return self.command

    def run(self, plant: Plant, reference: ArrayLike) -> LoopResult:
        """Run the loop against ``plant`` for one sample per entry of ``reference``."""
        ref = np.asarray(reference, dtype=float).reshape(-1)
        samples = ref.shape[0]
        n = self.settings.laguerre_order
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
        time = cast(FloatArray, np.arange(1, samples + 1) * dt)
        return LoopResult(time, ref, output, command, weights, phi, error, status, self.settings)
