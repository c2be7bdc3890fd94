"""
The controller settings as ROS parameters: the two profiles, and their map to ``LoopSettings``.

The identifier and the controller build the same ``loop.LoopSettings`` from their parameters
(``loop_settings``) and the same core objects from it as the offline loop does (``make_model``,
``make_identifier``, ``make_law``), so that a graph and ``ClosedLoop`` compute the same thing.

``control_profile`` (``robust`` by default, or ``paper``) is declared first; the defaults of the
other parameters are that profile's, and any of them can still be set on its own. A ROS
parameter cannot be None, so "not set" is written 0.0 (``laguerre_time_constant``,
``model_period``, ``static_gain``) or [0.0] (``initial_weights``). The parameter is named
``control_profile`` and not ``profile`` because config/ sets it under ``/**`` and the
reference_generator's ``profile`` is its reference profile.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import fields, replace
from typing import Any

from .parameters import Param, SHARED
from ..core.loop import ALGORITHMS, LoopSettings, model_pole, profile, PROFILES, PROJECTIONS
from ..core.model_input import ModelInput
from ..core.sample_guard import GuardSettings

CONTROL_PROFILE = Param('control_profile', 'robust',
                        'robust (the default: README, "Profiles") or paper (the article '
                        'literally); the defaults of the parameters below',
                        choices=tuple(PROFILES), read_only=True)

SETTINGS = tuple(f.name for f in fields(LoopSettings) if f.name != 'identify')
"""The ``LoopSettings`` fields that are ROS parameters, under the same names."""
UNSET = {'laguerre_time_constant': 0.0, 'model_period': 0.0, 'static_gain': 0.0,
         'initial_weights': [0.0], 'laguerre_pole': 0.9, 'identification_error_bound': 0.0}
"""The ROS value that stands for None (for laguerre_pole: the paper's 0.9, unused then)."""

MODEL = (
    Param('laguerre_pole', 0.9, 'Laguerre pole a at the model period, used when '
          'laguerre_time_constant is 0 (paper Table 1: 0.9)', -0.999, 0.999, read_only=True),
    Param('laguerre_time_constant', 5.0, 'Laguerre pole as a time constant tau, s: '
          'a = exp(-model period / tau); 0: use laguerre_pole', 0.0, 1e4, read_only=True),
    Param('laguerre_order', 5, 'number of Laguerre filters N (paper: 2 or 5)', 1, 20,
          read_only=True),
    Param('model_period', 0.01, 'period of the Laguerre model, identifier and law, s, a whole '
          'number of sample periods; 0: the sample period', 0.0, 10.0, read_only=True),
    Param('average_output', True, 'use the mean measurement over the model period (else the '
          'last one)', read_only=True),
    Param('model_input', 'voltage', 'model input: voltage, or signed squared voltage',
          choices=tuple(m.value for m in ModelInput), read_only=True),
    Param('prediction_horizon', 3, 'Hp, in model periods (paper: 3, 15, 30 samples)', 1, 10000),
    Param('gain_sign', 1.0, 'expected sign of the plant gain: +1.0 or -1.0', -1.0, 1.0,
          read_only=True),
    Param('static_gain', 1.4e-3, 'static gain of the initial model, m/V (tune gives it); 0: '
          'initial_weights', -1.0, 1.0, read_only=True),
    Param('initial_weights', [0.0], 'c0 (N values), used when static_gain is 0; [0.0]: the '
          'paper default (1e-3 in c0[0], zeros elsewhere)', read_only=True),
)
"""The settings the identifier and the controller share (set once, under /** in config/)."""

IDENTIFIER = (
    Param('algorithm', 'directional', 'directional (DF-RLS, the paper) or exponential forgetting',
          choices=ALGORITHMS, read_only=True),
    Param('forgetting_factor', 0.5, 'lambda (paper: 0.5 for DF-RLS, 0.99 for exponential)',
          0.01, 1.0),
    Param('dead_zone', 1e-3, 'DF-RLS dead zone eta on the regressor norm (paper: 1e-3)',
          0.0, 1e3),
    Param('initial_covariance', 1e5, 'P(0) = p0 I (paper: 1e5)', 1e-6, 1e12, read_only=True),
    Param('projection', 'covariance', 'covariance: keep the Phi and static gain of the model on '
          'the side of the plant (README, Profiles); none: the paper', choices=PROJECTIONS,
          read_only=True),
    Param('projection_floor', 0.01, 'floor on gain_sign Phi, share of that of the initial model',
          1e-6, 1.0, read_only=True),
    Param('static_gain_floor', 0.1, 'floor on gain_sign times the static gain, share of that of '
          'the initial model', 1e-6, 1.0, read_only=True),
    Param('leakage', 1e-3, 'share by which each update pulls the weights towards the initial '
          'ones (0: none, the paper)', 0.0, 0.5),
    Param('identification_error_bound', 0.01, 'a-priori errors beyond this, m, never reach P '
          'and C (skipped, counted; 100 in a row reset the identifier); 0: off (the paper)',
          0.0, 1.0, read_only=True),
)
"""The identifier's own settings."""

_GUARD = GuardSettings()
GUARD = (
    Param('measurement_min', _GUARD.measurement_min, 'sample guard: lowest physical '
          'measurement, m (rig B: -0.003)', -1.0, 1.0, read_only=True),
    Param('measurement_max', _GUARD.measurement_max, 'sample guard: highest physical '
          'measurement, m (rig B: 0.003)', -1.0, 1.0, read_only=True),
    Param('max_step', _GUARD.max_step, 'sample guard: largest change in one sample, m (the '
          'simulated wire: 1.2e-5)', 1e-9, 1.0, read_only=True),
    Param('input_limit', _GUARD.input_limit, 'sample guard: largest plausible |effort|, V',
          1e-3, 1e3, read_only=True),
    Param('fault_samples', _GUARD.fault_samples, 'sample guard: consecutive bad samples that '
          'make a sensor fault (0 V)', 1, 100000, read_only=True),
    Param('recovery_samples', _GUARD.recovery_samples, 'sample guard: consecutive good '
          'samples that end a sensor fault', 1, 100000, read_only=True),
    Param('stuck_time', _GUARD.stuck_time, 'sample guard: bit-identical measurements for this '
          'long while the input moves are a stuck sensor, s (0: off)', 0.0, 3600.0,
          read_only=True),
    Param('stuck_input', _GUARD.stuck_input, 'sample guard: the input change that makes '
          'identical measurements a stuck sensor, V', 0.0, 1e3, read_only=True),
)
"""The sample guard (``sample_guard``): the identifier and the controller run the same one, so
these are set once, under /** in config/."""


def guard_settings(values: Mapping[str, Any]) -> GuardSettings:
    """Return the sample guard's settings of a node's parameter values."""
    settings = GuardSettings(**{p.name: values[p.name] for p in GUARD})
    settings.check()
    return settings


def describe(profile_name: str, settings: LoopSettings, period: float, dt: float) -> str:
    """Return the start-up log line of a node that holds the model (identifier, controller)."""
    return (f'{profile_name} profile: pole {model_pole(settings, dt):.6g} at a model period '
            f'of {period:g} s, N = {settings.laguerre_order}, Hp = {settings.prediction_horizon} '
            'model periods, '
            f'projection {settings.projection}, leakage {settings.leakage:g}')


def to_ros(name: str, value: Any) -> Any:
    """Return the ROS parameter value of a LoopSettings value (None as UNSET)."""
    if value is None:
        return UNSET[name]
    if name == 'initial_weights':
        return [float(v) for v in value]
    return value


def profile_defaults(name: str) -> dict[str, Any]:
    """Return {parameter: default} of a profile, for the parameters of SETTINGS."""
    settings = profile(name)
    return {param: to_ros(param, getattr(settings, param)) for param in SETTINGS}


def with_defaults(params: Sequence[Param], defaults: Mapping[str, Any]) -> tuple[Param, ...]:
    """Return the parameters with the given defaults in place of their own."""
    return tuple(replace(p, default=defaults[p.name]) if p.name in defaults else p
                 for p in params)


def loop_settings(values: Mapping[str, Any]) -> LoopSettings:
    """
    Return the LoopSettings of a node's parameter values (over its control profile).

    Parameters the node does not have keep the profile's value. ``laguerre_time_constant`` > 0
    takes precedence over ``laguerre_pole``, and ``static_gain`` != 0 over ``initial_weights``.
    """
    base = profile(values.get('control_profile', 'robust'))
    changes: dict[str, Any] = {}
    for name in SETTINGS:
        if name not in values:
            continue
        value = values[name]
        if name == 'initial_weights':
            value = [float(v) for v in value]
        if name in UNSET and name != 'laguerre_pole' and value == UNSET[name]:
            value = None
        changes[name] = value
    if changes.get('laguerre_time_constant', base.laguerre_time_constant) is not None:
        changes['laguerre_pole'] = None
    elif changes.get('laguerre_pole') is None:
        changes['laguerre_pole'] = UNSET['laguerre_pole']
    if changes.get('static_gain', base.static_gain) is not None:
        changes['initial_weights'] = None
    if changes.get('gain_sign', base.gain_sign) not in (1.0, -1.0):
        raise ValueError(f'gain_sign must be +1.0 or -1.0 (the sign of the plant gain), got '
                         f'{changes["gain_sign"]!r}')
    return replace(base, **changes)


_ROBUST = profile_defaults('robust')
MODEL = with_defaults(MODEL, _ROBUST)
IDENTIFIER = with_defaults(IDENTIFIER, _ROBUST)


def _cell(value: Any) -> str:
    return f'`{value!r}`'


def readme_tables() -> dict[str, str]:
    """Return the README's parameter tables, by heading (test_readme.py checks them)."""
    from . import antagonistic_split, controller, plant, recorder, reference_generator
    own = (lambda module, skip: tuple(p for p in module.PARAMS if p.name not in skip))
    shared = {p.name for p in (CONTROL_PROFILE,) + SHARED + MODEL + GUARD}
    return {
        'shared': parameter_table(SHARED),
        'model': parameter_table((CONTROL_PROFILE,) + MODEL, profiles=True),
        'guard': parameter_table(GUARD),
        'identifier': parameter_table(IDENTIFIER, profiles=True),
        'controller': parameter_table(own(controller, shared | {p.name for p in IDENTIFIER})),
        'plant': parameter_table(own(plant, shared)),
        'antagonistic_split': parameter_table(antagonistic_split.PARAMS),
        'reference_generator': parameter_table(own(reference_generator, {'time_mode'})),
        'recorder': parameter_table(recorder.PARAMS),
    }


def parameter_table(params: Sequence[Param], profiles: bool = False) -> str:
    """
    Return a README table of parameters: name, default, range, changeable, description.

    With ``profiles``, the default is the robust profile's and a column gives the paper's
    (test_readme.py checks that the README holds these tables as generated).
    """
    paper = profile_defaults('paper')
    head = '| parameter | default |' + (' paper profile |' if profiles else '') + (
        ' range / choices | changeable | description |')
    lines = [head, '|' + '---|' * (head.count('|') - 1)]
    for p in params:
        if p.choices:
            bounds = ', '.join(p.choices)
        elif p.low is not None:
            bounds = f'{p.low:g} .. {p.high:g}'
        else:
            bounds = ''
        row = f'| `{p.name}` | {_cell(p.default)} |'
        if profiles:
            differs = p.name in paper and paper[p.name] != p.default
            row += f' {_cell(paper[p.name]) if differs else "same"} |'
        row += f' {bounds} | {"no" if p.read_only else "yes"} | {p.description} |'
        lines.append(row)
    return '\n'.join(lines)
