"""Node parameters: one ``Param`` list per node, validated as a batch, applied after."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult)
import rclpy
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from .schema import Param


class ConfigurationError(Exception):
    """A node cannot start with its parameters; the message says which and why."""


def descriptor(p: Param) -> ParameterDescriptor:
    """Return the ROS descriptor of a parameter: type, description, range, choices, access."""
    descriptor = ParameterDescriptor(name=p.name, description=p.description,
                                     read_only=p.read_only)
    if p.unit:
        descriptor.description += f' [{p.unit}]'
    if isinstance(p.default, bool):
        descriptor.type = ParameterType.PARAMETER_BOOL
    elif isinstance(p.default, int):
        descriptor.type = ParameterType.PARAMETER_INTEGER
        if p.low is not None and p.high is not None:
            descriptor.integer_range = [IntegerRange(
                from_value=int(p.low), to_value=int(p.high), step=1)]
    elif isinstance(p.default, float):
        descriptor.type = ParameterType.PARAMETER_DOUBLE
        if p.low is not None and p.high is not None:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(p.low), to_value=float(p.high), step=0.0)]
    elif isinstance(p.default, str):
        descriptor.type = ParameterType.PARAMETER_STRING
    elif isinstance(p.default, list):
        descriptor.type = (ParameterType.PARAMETER_STRING_ARRAY
                           if p.names or (p.default and isinstance(p.default[0], str))
                           else ParameterType.PARAMETER_DOUBLE_ARRAY)
    if p.choices:
        descriptor.additional_constraints = 'one of: ' + ', '.join(p.choices)
    return descriptor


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
                declared = self.declare_parameter(
                    p.name, Parameter.Type.STRING_ARRAY if p.names else p.default,
                    descriptor(p))
            except (InvalidParameterTypeException, InvalidParameterValueException) as error:
                raise ConfigurationError(f'parameter {p.name}: {error}') from None
            if p.names and declared.value is None:  # not set: none
                self._params[p.name] = p
                self.values[p.name] = []
                continue
            reason = p.check(declared.value)
            if reason:
                raise ConfigurationError(f'parameter {p.name}: {reason}')
            self._params[p.name] = p
            self.values[p.name] = declared.value

    def declare_joints(self, joints: Sequence[str],
                       params: Sequence[Param]) -> dict[str, list[Any]]:
        """
        Declare ``<joint>.<name>`` for every joint and every parameter given; their values.

        The setting of one joint of several: its default is the node's own value of ``name``
        (declared before), so that a parameter file sets what all joints share once and what
        differs per joint (``index.static_gain``); range, unit and access are ``name``'s.
        Returns {name: [the value of each joint, in the order of ``joints``]}.
        """
        values: dict[str, list[Any]] = {p.name: [] for p in params}
        for joint in joints:
            self.declare([replace(p, name=f'{joint}.{p.name}', default=self.values[p.name],
                                  description=f'joint {joint}: {p.description}')
                          for p in params])
            for p in params:
                values[p.name].append(self.values[f'{joint}.{p.name}'])
        return values

    def check_values(self) -> None:
        """Run ``checks`` on the declared values; raise ConfigurationError with the reason."""
        for check in self.checks:
            reason = check(self.values)
            if reason:
                raise ConfigurationError(reason)

    def _on_set(self, parameters: list[rclpy.parameter.Parameter]) -> SetParametersResult:
        """Validate a batch on the merged values; apply nothing (see _post_set)."""
        merged = dict(self.values)
        for parameter in parameters:
            p = self._params.get(parameter.name)
            if p is None:
                continue  # not one of ours (use_sim_time) or being declared
            reason = p.check(parameter.value)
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
