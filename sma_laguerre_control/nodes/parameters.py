"""Node parameters: one ``Param`` list per node, validated as a batch, applied after."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
import math
import sys
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult)
import rclpy
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node


class ConfigurationError(Exception):
    """A node cannot start with its parameters; the message says which and why."""


@dataclass(frozen=True)
class Param:
    """One parameter: declared once, with its description and range."""

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False
    """Read-only parameters are set at start (command line or YAML) and never after."""

    def descriptor(self) -> ParameterDescriptor:
        """Return the ROS descriptor of the parameter."""
        descriptor = ParameterDescriptor(name=self.name, description=self.description,
                                         read_only=self.read_only)
        if isinstance(self.default, bool):
            descriptor.type = ParameterType.PARAMETER_BOOL
        elif isinstance(self.default, int):
            descriptor.type = ParameterType.PARAMETER_INTEGER
            if self.low is not None:
                descriptor.integer_range = [IntegerRange(
                    from_value=int(self.low), to_value=int(self.high), step=1)]
        elif isinstance(self.default, float):
            descriptor.type = ParameterType.PARAMETER_DOUBLE
            if self.low is not None:
                descriptor.floating_point_range = [FloatingPointRange(
                    from_value=float(self.low), to_value=float(self.high), step=0.0)]
        elif isinstance(self.default, str):
            descriptor.type = ParameterType.PARAMETER_STRING
        elif isinstance(self.default, list):
            descriptor.type = (ParameterType.PARAMETER_DOUBLE_ARRAY
                               if not self.default or isinstance(self.default[0], float)
                               else ParameterType.PARAMETER_STRING_ARRAY)
        if self.choices:
            descriptor.additional_constraints = 'one of: ' + ', '.join(self.choices)
        return descriptor


SHARED = (
    Param('sample_rate', 1000.0, 'sample rate, Hz (paper: 1 kHz)', 1.0, 10000.0, read_only=True),
    Param('time_mode', 'realtime',
          'realtime: wall clock; lockstep: simulated time on /clock, one sample at a time',
          choices=('realtime', 'lockstep'), read_only=True),
)
"""Parameters every node on the sample stream needs: set once for all (the /** of config/)."""


class ParameterizedNode(Node):
    """
    A node whose parameters are declared from ``Param`` lists and checked when set.

    A batch of changes (``ros2 param set``, ``set_parameters_atomically``, a YAML load) is
    validated on the *merged* values: the values in force, overlaid with the whole batch; so
    a pair that only works together (voltage_min 4 with voltage_max 5 over [0, 3]) is
    accepted, and a pair that does not is refused. Only an accepted batch is applied, after
    rclpy has stored it (its post-set callback), so that a refused batch changes nothing: not
    the parameters, not the objects the node runs. rclpy itself enforces the types, ranges
    and read-only flags.

    ``checks`` are functions of the merged values that return the reason a batch is refused,
    or None. ``on_change`` maps a run-time-changeable parameter to a function that applies
    its new value (``values`` already holds the whole batch when it runs).
    """

    def __init__(self, name: str, params: Sequence[Param],
                 defaults: Callable[[dict[str, Any]], dict[str, Any]] | None = None,
                 **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self._params: dict[str, Param] = {}
        self.on_change: dict[str, Callable[[Any], None]] = {}
        self.checks: list[Callable[[Mapping[str, Any]], str | None]] = []
        self.values: dict[str, Any] = {}
        if defaults is None:
            self.declare(params)
        else:  # the first parameter chooses the defaults of the others (control_profile)
            self.declare(params[:1])
            chosen = defaults(self.values)
            self.declare([replace(p, default=chosen[p.name]) if p.name in chosen else p
                          for p in params[1:]])
        self.add_on_set_parameters_callback(self._on_set)
        self.add_post_set_parameters_callback(self._post_set)

    def declare(self, params: Sequence[Param]) -> None:
        """Declare parameters (from overrides, else defaults) and check them."""
        for p in params:
            try:
                declared = self.declare_parameter(p.name, p.default, p.descriptor())
            except (InvalidParameterTypeException, InvalidParameterValueException) as error:
                raise ConfigurationError(f'parameter {p.name}: {error}') from None
            reason = self._check(p, declared.value)
            if reason:
                raise ConfigurationError(f'parameter {p.name}: {reason}')
            self._params[p.name] = p
            self.values[p.name] = declared.value

    def check_values(self) -> None:
        """Run ``checks`` on the declared values; raise ConfigurationError with the reason."""
        for check in self.checks:
            reason = check(self.values)
            if reason:
                raise ConfigurationError(reason)

    @staticmethod
    def _check(p: Param, value: Any) -> str | None:
        if p.choices and value not in p.choices:
            return f'{value!r} is not one of {", ".join(p.choices)}'
        if isinstance(value, float) and not math.isfinite(value):
            return f'{value!r} is not a finite number'
        return None

    def _on_set(self, parameters: list[rclpy.parameter.Parameter]) -> SetParametersResult:
        """Validate a batch on the merged values; apply nothing (see _post_set)."""
        merged = dict(self.values)
        for parameter in parameters:
            p = self._params.get(parameter.name)
            if p is None:
                continue  # not one of ours (use_sim_time) or being declared
            reason = self._check(p, parameter.value)
            if reason is None and not p.read_only and parameter.name not in self.on_change:
                reason = 'this parameter cannot change while the node runs'
            if reason:
                return SetParametersResult(successful=False,
                                           reason=f'{parameter.name}: {reason}')
            merged[parameter.name] = parameter.value
        for check in self.checks:
            reason = check(merged)
            if reason:
                names = ', '.join(p.name for p in parameters)
                return SetParametersResult(successful=False,
                                           reason=f'{names}: {reason}; nothing changed')
        return SetParametersResult(successful=True)

    def _post_set(self, parameters: list[rclpy.parameter.Parameter]) -> None:
        """Apply an accepted batch: first all values, then each change."""
        changed = [p for p in parameters if p.name in self._params]
        for parameter in changed:
            self.values[parameter.name] = parameter.value
        for parameter in changed:
            apply = self.on_change.get(parameter.name)
            if apply is not None:
                apply(parameter.value)


def usage(node_class: type[Node], params: Sequence[Param]) -> str:
    """Return the ``--help`` text of a node: its description and its parameters."""
    module = sys.modules[node_class.__module__]
    lines = [(module.__doc__ or '').strip(), '', 'parameters (--ros-args -p name:=value):']
    for p in params:
        bounds = f' [{p.low:g}, {p.high:g}]' if p.low is not None else ''
        choices = f' {{{", ".join(p.choices)}}}' if p.choices else ''
        access = ' (read-only)' if p.read_only else ''
        lines.append(f'  {p.name} = {p.default!r}{bounds}{choices}{access}: {p.description}')
    return '\n'.join(lines)
