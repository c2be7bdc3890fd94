"""
The paper's experiments on the simulated rigs, offline (no ROS), with the nodes' core code.

Each run is the offline closed loop (``loop.ClosedLoop``, or the PI baseline) on a rig seen
through its sensor (``plant.MeasuredPlant``), optionally with a disturbance schedule, over a
reference profile from sim/references. ``run(spec)`` returns the criteria (``analysis``),
figures the experiments need (identification error variance, weight bursts, shares of
saturation and of sign violations) and decimated signals for the plots.

Unstable (the paper's "n.a."): more than half of the steps do not settle, or MSSE > 50 %:
with saturation the loop cannot diverge, it is pinned at a limit or cycles instead.

A sine or a chirp reference has no steps: such a run has no step criteria (NaN) and its
frequency response instead (``Result.response``, ``analysis.frequency``), fitted after a
settling transient (``settle_time``). Unstable, then: at more than half of its points, what
the fit leaves of the output exceeds the fundamental (``NOT_FOLLOWING``): pinned at a limit or
cycling, it does not follow the reference.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import functools
import math
from typing import Any, cast

import numpy as np

from .tuning import HandTuning, tune_hand, tune_rig
from .. import analysis
from ..core import sample_guard
from ..core.control import LawStatus, PIController, SATURATED, status_share
from ..core.loop import ClosedLoop, LoopSettings, profile
from ..plant import MeasuredHand, MeasuredPlant, SingleWire
from ..scenario.disturbances import load_disturbances
from ..scenario.hands import HandRig, load_any_rig, load_hand
from ..scenario.references import load_reference, ReferenceProfile
from ..scenario.rigs import load_rig, Rig

DT = 1e-3
MM = 1e-3
"""r read for an output in mm: r (in m^2/V^2) = r_paper * MM**2."""
PAPER_TABLE2 = {
    (30, 1e-2): (0.8, 12.8, 34.2, 1.4), (30, 1e-4): (15.0, 16.0, 11.7, 14.6),
    (30, 0.0): (14.2, 22.5, 0.0, 14.4), (15, 1e-2): None, (15, 1e-4): (7.6, 12.7, 0.0, 5.9),
    (15, 0.0): (4.7, 11.0, 0.0, 8.7), (3, 1e-2): None, (3, 1e-4): (3.7, 8.3, 6.8, 0.0),
    (3, 0.0): (0.7, 5.3, 0.0, 0.5),
}
"""The paper's Table 2: (Hp, r) -> (MO %, MST s, MSSE %, MOS %), None for n.a."""
FREQUENCIES = (0.01, 0.02, 0.05, 0.1, 0.15, 0.2)
"""
The sine runs of the frequency experiment, Hz (0.01 to 0.2 Hz: the band of the paper's steps).

0.15 Hz because the ratio falls from about 1 at 0.1 Hz to under 0.5 at 0.2 Hz on both rigs.
"""
CHIRP_TAIL = 2
"""Cycles a chirp run goes on at its end frequency after the sweep: points at that frequency."""
NOT_FOLLOWING = 1.0
"""The distortion (``analysis.Response``) above which the output does not follow a sine."""
SETTLE = 20.0
"""
The least transient left out of a sine's or a chirp's fit, s.

A run starts from rest (rig A at 0 mm) with the reference at its offset: the wire heats to
mid-stroke and the identifier adapts in its first seconds (the steps settle in 2 to 8 s, their
settling times in docs/results.md); 20 s leaves that out with a margin. A sine leaves out at
least one period (``settle_time``).
"""
SINE_PERIODS = 3
"""The least whole periods a sine run fits after its transient."""
SINE_FIT = 60.0
"""The least time a sine run fits after its transient, s (more periods where they are short)."""


def settle_time(frequency: float) -> float:
    """Return the transient a sine run at ``frequency`` Hz leaves out: one period, >= SETTLE."""
    return max(1.0 / frequency, SETTLE)


def sine_duration(frequency: float) -> float:
    """
    Return the length of a sine run at ``frequency`` Hz, s.

    Its transient, then max(SINE_PERIODS, the periods in SINE_FIT s) whole periods.
    """
    periods = max(SINE_PERIODS, math.ceil(SINE_FIT * frequency - 1e-9))
    return settle_time(frequency) + periods / frequency


@dataclass
class Spec:
    """One run."""

    experiment: str
    label: str
    rig: str = 'single_wire'
    output_unit: str = 'm'
    """
    The unit the paper's r refers to: 'm' (SI, as the package runs) or 'mm'.

    With 'mm', ``settings['control_weight']`` is r as the paper writes it for an output in mm,
    and the loop gets r x 1e-6 (``loop_settings``).
    """
    controller: str = 'adaptive'
    """'adaptive' or 'pi'."""
    pi: tuple[float, float] | None = None
    """(kp, ti) of the PI baseline."""
    disturbances: str | None = None
    reference: str = 'variable_steps'
    """The reference profile in sim/references (or a path)."""
    step_duration: float | None = None
    """Stretch a steps profile to this many seconds per step (None: the profile's)."""
    frequency: float | None = None
    """Run a sine profile at this frequency, Hz (None: the profile's period); a sine only."""
    scale: float = 1.0
    offset: float = 0.0
    duration: float | None = None
    seed: int = 0
    keep_signals: bool = False
    profile: str = 'robust'
    """'robust' (the default) or 'paper' (``loop.PROFILES``)."""
    settings: dict[str, Any] = field(default_factory=dict)
    """The controller settings: ``LoopSettings`` fields over the profile's (``loop_settings``)."""
    variant: str = ''
    """What ``settings`` changes, for the report (the levers experiment)."""

    def loop_settings(self, rig: Rig | None = None) -> LoopSettings:
        """
        Return the run's effective controller settings (``rig``: its loaded parameters).

        The profile's; under the robust profile the rig's tuned settings over them
        (``tuned_settings``); ``settings`` over those; ``control_weight`` scaled to SI for an
        ``output_unit`` of 'mm'; and the rig's supply limit as the voltage limits (signed on an
        antagonistic rig, over any in ``settings``).
        """
        if self.output_unit not in ('m', 'mm'):
            raise ValueError(f"output_unit must be 'm' or 'mm', got {self.output_unit!r}")
        rig = rig or load_rig(self.rig)
        chosen = profile(self.profile, **self.settings)
        if self.profile == 'robust':
            tuned = tuned_settings(rig, chosen.model_input)
            chosen = profile(self.profile, **{**tuned, **self.settings})
        u_max = rig.supply_limit
        u_min = -u_max if rig.kind == 'antagonistic' else 0.0  # a signed command, split by sign
        r = chosen.control_weight * (MM * MM if self.output_unit == 'mm' else 1.0)
        return replace(chosen, control_weight=r, voltage_min=u_min, voltage_max=u_max)


@dataclass
class Result:
    """What one run yields."""

    spec: Spec
    settings: LoopSettings
    """The run's effective controller settings (``Spec.loop_settings``)."""
    steps: list[analysis.Step]
    means: analysis.Means
    unstable: bool
    saturated_share: float
    sign_violated_share: float
    identification_error_variance: float
    peak_weight: float
    burst_seconds: float
    final_weights: list[float]
    wall_seconds: float
    identifier_resets: int = 0
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    chatter: analysis.Chatter | None = None
    projections: int = 0
    """Identifier updates the sign projection moved (robust profile)."""
    guarded_samples: int = 0
    """Samples the sample guard found bad (0 on a clean sensor: the guard changed nothing)."""
    outliers: int = 0
    """Identifier updates skipped for an a-priori error beyond ``error_bound``."""
    response: list[analysis.Response] = field(default_factory=list)
    """
    A sine or a chirp run's frequency response (``frequency_response``): one point for a sine,
    one per cycle for a chirp; none for steps, or for a sine too short to fit one period.
    """

    def entry(self) -> dict[str, Any]:
        """
        Return the sweep --json entry.

        The settings under their ``LoopSettings`` names; ``control_weight`` is r as the spec
        writes it, in ``output_unit`` (the loop's, in SI, differs for 'mm').
        """
        s, c = self.spec, self.settings
        return {'experiment': s.experiment, 'label': s.label,
                'prediction_horizon': c.prediction_horizon,
                'control_weight': profile(s.profile, **s.settings).control_weight,
                'output_unit': s.output_unit, 'laguerre_order': c.laguerre_order,
                'algorithm': s.controller if s.controller == 'pi'
                else c.algorithm, 'MO': self.means.MO, 'MST': self.means.MST,
                'MSSE': self.means.MSSE, 'MOS': self.means.MOS, 'unstable': self.unstable,
                'unsettled_steps': self.means.unsettled, 'saturated_share': self.saturated_share,
                'sign_violated_share': self.sign_violated_share,
                'identification_error_variance': self.identification_error_variance,
                'peak_weight': self.peak_weight, 'burst_seconds': self.burst_seconds,
                'identifier_resets': self.identifier_resets, 'rig': s.rig,
                'profile': s.profile if s.controller != 'pi' else None, 'seed': s.seed,
                'projections': self.projections, 'variant': s.variant or None,
                'step_duration': s.step_duration, 'guarded_samples': self.guarded_samples,
                'outliers': self.outliers, 'reference': s.reference, 'frequency': s.frequency,
                'response': [q.as_dict() for q in self.response],
                **(self.chatter.as_dict() if self.chatter else {})}


class _Disturbed:
    """A measured rig whose disturbance inputs follow a schedule in simulated time."""

    def __init__(self, plant: MeasuredPlant, schedule) -> None:
        self.plant = plant
        self.schedule = schedule

    def step(self, u: float, dt: float) -> float:
        self.schedule.apply(self.plant.rig, self.plant.rig.time)
        return self.plant.step(u, dt)


def make_plant(spec: Spec, rig: Rig | HandRig | None = None):
    """
    Return the measured (and disturbed) rig of a run (``rig``: its loaded parameters).

    A hand (a ``HandRig``, or ``spec.rig`` naming a hand file) gives a ``MeasuredHand``:
    ``step(commands (K,), dt) -> measurements (K,)``, its sensors seeded from ``spec.seed``
    (``plant.joint_seeds``); a disturbance schedule then blows on every joint.
    """
    rig = rig or load_any_rig(spec.rig)
    if isinstance(rig, HandRig):
        return _disturbed(MeasuredHand(rig.build(), rig.make_sensor(spec.seed)), spec)
    plant = MeasuredPlant(rig.build(), rig.make_sensor(spec.seed))
    return _disturbed(plant, spec)


def _disturbed(plant, spec: Spec):
    if spec.disturbances:
        return _Disturbed(plant, load_disturbances(spec.disturbances))
    return plant


def reference_shape(spec: Spec) -> ReferenceProfile:
    """Return the reference profile of a run: scaled, shifted, stretched or at its frequency."""
    shape = load_reference(spec.reference).scaled(spec.scale, spec.offset)
    if spec.step_duration is not None and shape.profile == 'steps':
        shape.step_duration = float(spec.step_duration)
    if spec.frequency is not None:
        if shape.profile != 'sine':
            raise ValueError(f'Spec.frequency is for a sine profile; {spec.reference!r} is a '
                             f'{shape.profile} profile')
        if not (math.isfinite(spec.frequency) and spec.frequency > 0.0):
            raise ValueError(f'Spec.frequency must be > 0 Hz, got {spec.frequency!r}')
        shape.period = 1.0 / spec.frequency
    return shape


def reference_of(spec: Spec, shape: ReferenceProfile | None = None) -> np.ndarray:
    """Return the reference per sample of a run (``shape``: its ``reference_shape``)."""
    shape = shape or reference_shape(spec)
    duration = spec.duration or shape.duration
    t = np.arange(int(round(duration / DT))) * DT
    return np.array([shape.value(x) for x in t])


def frequency_response(shape: ReferenceProfile, time: np.ndarray, reference: np.ndarray,
                       output: np.ndarray) -> list[analysis.Response]:
    """
    Return a sine or a chirp run's frequency response (``analysis.frequency``).

    A sine: one point, over the whole periods after ``settle_time`` (none if not one fits). A
    chirp: one point per cycle after SETTLE, at the phase of sample k at k DT (as
    ``reference_of`` samples the profile).
    """
    if shape.profile == 'sine':
        frequency = shape.frequency(0.0)
        settle = settle_time(frequency)
        if time.shape[0] * DT < settle + 1.0 / frequency:
            return []
        return [analysis.sine_response(time, reference, output, frequency, settle)]
    if shape.profile == 'chirp':
        phase = np.array([shape.phase(k * DT) for k in range(reference.shape[0])])
        return analysis.chirp_response(time, reference, output, phase, SETTLE)
    return []


def run_pi(plant, reference: np.ndarray, pi: PIController) -> dict[str, np.ndarray]:
    """Run the PI baseline; return its signals."""
    n = reference.shape[0]
    output = np.empty(n)
    command = np.empty(n)
    status = np.empty(n, dtype=np.int64)
    u = 0.0
    for k in range(n):
        y = plant.step(u, DT)
        u = pi.compute(float(reference[k]), y)
        output[k], command[k], status[k] = y, u, pi.status
    return {'output': output, 'command': command, 'status': status}


def bursts(weights: np.ndarray) -> tuple[float, float]:
    """Return (peak max|c|, seconds with max|c| above 10 times its median over the run)."""
    magnitude = np.max(np.abs(weights), axis=1)
    threshold = 10.0 * float(np.median(magnitude))
    return float(magnitude.max()), float(np.count_nonzero(magnitude > threshold) * DT)


@functools.lru_cache(maxsize=8)
def _tuned(path: str, model_input: str) -> tuple[tuple[str, float], ...]:
    _model, recommendation = tune_rig(load_rig(path), model_input, DT)
    return tuple(recommendation.settings().items())


def tuned_settings(rig: Rig, model_input: str = 'voltage') -> dict[str, float]:
    """
    Return the robust profile's rig-dependent settings for a rig, as ``tune`` recommends them.

    The robust runs of the sweep use them (a ``Spec.settings`` entry still overrides), so that
    any rig file given with ``--rig`` is run with settings of its own (tuning, module docstring).
    """
    return dict(_tuned(str(rig.path), model_input))


@functools.lru_cache(maxsize=4)
def _tuned_hand(path: str, model_input: str) -> HandTuning:
    return tune_hand(load_hand(path), model_input, DT)


def tuned_hand(rig: HandRig, model_input: str = 'voltage') -> HandTuning:
    """
    Return a hand's per-joint settings, as ``tune --rig`` recommends them (cached per file).

    ``tuned_hand(rig).joint_settings(name)`` are a joint's ``LoopSettings`` fields (its own
    Laguerre time constant and static gain, the hand's model period); ``tuned_settings`` takes
    one-joint rigs only, not the ``Rig`` of a hand's joint (whose file is the hand's).
    """
    return _tuned_hand(str(rig.path), model_input)


def run(spec: Spec) -> Result:
    """Run one experiment and return its result."""
    import time as clock
    start = clock.perf_counter()
    shape = reference_shape(spec)
    reference = reference_of(spec, shape)
    rig = load_rig(spec.rig)
    plant = make_plant(spec, rig)
    settings = spec.loop_settings(rig)
    u_min, u_max = settings.voltage_min, settings.voltage_max
    weights = np.zeros((0, settings.laguerre_order))
    error_variance = math.nan
    resets = 0
    projections = 0
    guarded = outliers = 0
    if spec.controller == 'pi':
        kp, ti = cast('tuple[float, float]', spec.pi)  # None fails here as before: TypeError
        signals = run_pi(plant, reference, PIController(kp, ti, DT, u_min, u_max))
        time = np.arange(1, reference.shape[0] + 1) * DT
    else:
        loop = ClosedLoop(settings, DT, sample_guard.for_rig(rig.kind))
        result = loop.run(plant, reference)
        resets = loop.identifier_resets
        projections = loop.identifier.projections
        guarded, outliers = loop.guard.bad_samples, loop.identifier.outliers
        signals = {'output': result.output, 'command': result.command,
                   'status': result.status}
        weights = result.weights
        time = result.time
        error_variance = float(np.var(result.prediction_error[int(1.0 / DT):]))
    response: list[analysis.Response] = []
    if shape.profile == 'steps':
        rows = analysis.steps(time, reference, signals['output'])
        m = analysis.means(rows)
        unstable = m.unsettled > len(rows) / 2 or m.MSSE > 50.0
    else:  # no steps: every sample would be one
        rows, m = [], analysis.Means(math.nan, math.nan, math.nan, math.nan, 0)
        response = frequency_response(shape, time, reference, signals['output'])
        unstable = sum(q.distortion > NOT_FOLLOWING for q in response) > len(response) / 2
    status = signals['status']
    saturated = status_share(status, SATURATED)
    violated = status_share(status, LawStatus.SIGN_VIOLATED)
    peak, burst = bursts(weights) if weights.size else (math.nan, math.nan)
    chatter = analysis.chatter(time, reference, signals['command'], u_min, u_max)
    kept = {}
    if spec.keep_signals:
        stride = 20
        kept = {'time': time[::stride], 'reference': reference[::stride],
                'output': signals['output'][::stride], 'command': signals['command'][::stride]}
        if weights.size:
            kept['weights'] = weights[::stride]
    return Result(spec, settings, rows, m, unstable, saturated, violated, error_variance, peak,
                  burst, [float(c) for c in weights[-1]] if weights.size else [],
                  clock.perf_counter() - start, resets, kept, chatter, projections, guarded,
                  outliers, response)


def pi_tuning(rig: str = 'single_wire') -> tuple[float, float, dict[str, float]]:
    """
    Tune the PI baseline by SIMC (Skogestad 2003) from an open-loop step of the rig.

    The rig is brought to 2.2 V from below (the heating branch, mid-stroke), then stepped to
    2.4 V; a first-order-plus-dead-time model is fitted (gain K from the change, dead time at
    5 % of it, time constant at 63 %). SIMC with tau_c = theta: kp = tau / (K (tau_c + theta)),
    ti = min(tau, 4 (tau_c + theta)). Returns (kp, ti, the fitted model).
    """
    plant = SingleWire(load_rig(rig))
    for _ in range(int(40.0 / DT)):
        plant.step(2.2, DT)
    before = plant.displacement
    y = np.array([plant.step(2.4, DT) for _ in range(int(40.0 / DT))])
    gain = (y[-1] - before) / 0.2
    change = y - before
    theta = float(np.argmax(change >= 0.05 * change[-1]) * DT)
    tau = float(np.argmax(change >= 0.632 * change[-1]) * DT) - theta
    kp = tau / (gain * 2.0 * theta)
    ti = min(tau, 8.0 * theta)
    return kp, ti, {'gain m/V': gain, 'dead time s': theta, 'time constant s': tau}
