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

from collections.abc import Mapping
from dataclasses import fields, replace
from typing import Any

from .schema import Param
from ..core.loop import ALGORITHMS, LoopSettings, model_pole, profile, PROFILES, PROJECTIONS
from ..core.model_input import ModelInput
from ..core.sample_guard import GuardSettings

CONTROL_PROFILE = Param('control_profile', 'robust',
                        'robust (the default: docs/controller.md, "Profiles") or paper (the '
                        'article literally); the defaults of the controller settings',
                        choices=tuple(PROFILES), read_only=True)

SETTINGS = tuple(f.name for f in fields(LoopSettings) if f.name != 'identify')
"""The ``LoopSettings`` fields that are ROS parameters, under the same names."""
UNSET = {'laguerre_time_constant': 0.0, 'model_period': 0.0, 'static_gain': 0.0,
         'initial_weights': [0.0], 'laguerre_pole': 0.9, 'identification_error_bound': 0.0}
"""The ROS value that stands for None (for laguerre_pole: the paper's 0.9, unused then)."""


def to_ros(name: str, value: Any) -> Any:
    """Return the ROS parameter value of a LoopSettings value (None as UNSET)."""
    if value is None:
        return UNSET[name]
    if name == 'initial_weights':
        return [float(v) for v in value]
    return value


def setting(name: str, description: str, unit: str = '', low: float | None = None,
            high: float | None = None, choices: tuple[str, ...] = (),
            read_only: bool = True) -> Param:
    """Return the parameter of a ``LoopSettings`` field: its default is the robust profile's."""
    return Param(name, to_ros(name, getattr(LoopSettings(), name)), description, low, high,
                 choices, read_only, unit=unit)


MODEL = (
    setting('laguerre_pole', 'Laguerre pole a at the model period, used when '
            'laguerre_time_constant is 0 (paper Table 1: 0.9)', '', -0.999, 0.999),
    setting('laguerre_time_constant', 'Laguerre pole as a time constant tau: '
            'a = exp(-model period / tau); 0: use laguerre_pole', 's', 0.0, 1e4),
    setting('laguerre_order', 'number of Laguerre filters N (paper: 2 or 5)', '', 1, 20),
    setting('model_period', 'period of the Laguerre model, identifier and law, a whole number '
            'of sample periods; 0: the sample period', 's', 0.0, 10.0),
    setting('average_output', 'use the mean measurement over the model period (else the last '
            'one)'),
    setting('model_input', 'model input: voltage, or signed squared voltage',
            choices=tuple(m.value for m in ModelInput)),
    setting('prediction_horizon', 'Hp, in model periods (paper: 3, 15, 30 samples)', '', 1,
            10000, read_only=False),
    setting('gain_sign', 'expected sign of the plant gain: +1.0 or -1.0', '', -1.0, 1.0),
    setting('static_gain', 'static gain of the initial model (tune gives it; m/V^2 for the '
            'squared model input); 0: initial_weights', 'm/V', -1.0, 1.0),
    setting('initial_weights', 'c0 (N values), used when static_gain is 0; [0.0]: the paper '
            'default (1e-3 in c0[0], zeros elsewhere)'),
)
"""The settings the identifier and the controller share (set once, under /** in config/)."""

IDENTIFIER = (
    setting('algorithm', 'directional (DF-RLS, the paper) or exponential forgetting',
            choices=ALGORITHMS),
    setting('forgetting_factor', 'lambda (paper: 0.5 for DF-RLS, 0.99 for exponential)', '',
            0.01, 1.0, read_only=False),
    setting('dead_zone', 'DF-RLS dead zone eta on the regressor norm (paper: 1e-3)', '', 0.0,
            1e3, read_only=False),
    setting('initial_covariance', 'P(0) = p0 I (paper: 1e5)', '', 1e-6, 1e12),
    setting('projection', 'covariance: keep the Phi and static gain of the model on the side of '
            'the plant (docs/controller.md, "Profiles"); none: the paper', choices=PROJECTIONS),
    setting('projection_floor', 'floor on gain_sign Phi, share of that of the initial model', '',
            1e-6, 1.0),
    setting('static_gain_floor', 'floor on gain_sign times the static gain, share of that of the '
            'initial model', '', 1e-6, 1.0),
    setting('leakage', 'share by which each update pulls the weights towards the initial ones '
            '(0: none, the paper)', '', 0.0, 0.5, read_only=False),
    setting('identification_error_bound', 'a-priori errors beyond this never reach P and C '
            '(skipped, counted; 100 in a row reset the identifier); 0: off (the paper)', 'm',
            0.0, 1.0),
)
"""The identifier's own settings."""

CONTROLLER = (
    setting('control_weight', 'r of eq. 21 (paper: 0, 1e-4, 1e-2)', '', 0.0, 1e6,
            read_only=False),
    setting('voltage_min', 'lower command limit (rig B: -3)', 'V', -48.0, 48.0, read_only=False),
    setting('voltage_max', 'upper command limit', 'V', -48.0, 48.0, read_only=False),
    setting('hold_command', 'hold the command between model ticks; false: the law at every '
            'sample, from the latest measurement and the state of the last tick'),
)
"""The controller's own settings."""

_GUARD = GuardSettings()
GUARD = (
    Param('measurement_min', _GUARD.measurement_min, 'sample guard: lowest physical '
          'measurement (rig B: -0.003)', -1.0, 1.0, read_only=True, unit='m'),
    Param('measurement_max', _GUARD.measurement_max, 'sample guard: highest physical '
          'measurement (rig B: 0.003)', -1.0, 1.0, read_only=True, unit='m'),
    Param('max_step', _GUARD.max_step, 'sample guard: largest change in one sample (the '
          'simulated wire: 1.2e-5)', 1e-9, 1.0, read_only=True, unit='m'),
    Param('input_limit', _GUARD.input_limit, 'sample guard: largest plausible |effort|', 1e-3,
          1e3, read_only=True, unit='V'),
    Param('fault_samples', _GUARD.fault_samples, 'sample guard: consecutive bad samples that '
          'make a sensor fault (0 V)', 1, 100000, read_only=True),
    Param('recovery_samples', _GUARD.recovery_samples, 'sample guard: consecutive good '
          'samples that end a sensor fault', 1, 100000, read_only=True),
    Param('stuck_time', _GUARD.stuck_time, 'sample guard: bit-identical measurements for this '
          'long while the input moves are a stuck sensor (0: off)', 0.0, 3600.0,
          read_only=True, unit='s'),
    Param('stuck_input', _GUARD.stuck_input, 'sample guard: the input change that makes '
          'identical measurements a stuck sensor', 0.0, 1e3, read_only=True, unit='V'),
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


def profile_defaults(name: str) -> dict[str, Any]:
    """Return {parameter: default} of a profile, for the parameters of SETTINGS."""
    settings = profile(name)
    return {param: to_ros(param, getattr(settings, param)) for param in SETTINGS}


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
