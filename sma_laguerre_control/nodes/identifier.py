"""
The online identifier: DF-RLS (or exponential forgetting) on the Laguerre state.

On every joint_states sample k the model state takes the input applied over the last period
(``effort``) and the measured displacement. At a model tick (every sample with the paper
profile, every ``model_period`` with the robust one) it advances the Laguerre state with the
mean input of the period and updates the weights with the measurement of the tick (or their
mean over the period, ``average_output``): ``C = update(l, y)``, projected so that the model's
gains keep the plant's sign (``projection``) and leaked towards the initial weights
(``leakage``). It publishes the weights in force on laguerre_weights at every sample, tagged
with the sample time, so that the lockstep controller can wait for them. A sample it has
already answered (a lockstep repeat) is answered again with the same weights. ``~/reset``
(std_srvs/Trigger) returns the identifier to its initial weights and covariance.

Each sample first passes the sample guard (``sample_guard``, the same one the controller
runs): a model period that holds a bad sample, or a sensor fault, does not update the weights;
an a-priori error beyond ``identification_error_bound`` is skipped too (counted on
/diagnostics). The objects are the offline loop's (``loop.make_front``,
``loop.make_identifier``), built from the same ``LoopSettings`` and ``GuardSettings``
(``settings.loop_settings``, ``settings.guard_settings``).

With ``joints`` set (a hand), the node identifies every joint at once, one message per sample
for all of them (``nodes.joints.identifier``).
"""

from __future__ import annotations

from dataclasses import replace
from functools import partial
import math
import sys

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from std_srvs.srv import Trigger

from .diagnostics import Diagnostics, ERROR, OK, WARN
from .joints.identifier import JointsIdentifier
from .measurement import read_sample
from .parameters import ConfigurationError, ParameterizedNode
from .process import main_for
from .qos import SAMPLE_QOS
from .schema import JOINTS, SHARED
from .settings import (
    CONTROL_PROFILE, describe, GUARD, guard_settings, IDENTIFIER, loop_settings, MODEL,
    profile_defaults)
from ..contract import (
    MEASUREMENT, nanoseconds, pack_time, pack_weights, seconds, WEIGHTS, weights_data,
    weights_dimension, WEIGHTS_OFFSET)
from ..core.loop import make_front, make_identifier, RETUNABLE, sign_constraint

PARAMS = (CONTROL_PROFILE,) + SHARED + MODEL + GUARD + IDENTIFIER + (JOINTS,)


class IdentifierNode(ParameterizedNode):
    """The online identifier (see the module docstring)."""

    PARAMS = PARAMS

    def __init__(self) -> None:
        super().__init__('identifier', PARAMS,
                         lambda v: profile_defaults(v['control_profile']))
        v = self.values
        if v['joints']:  # several joints: their work is nodes.joints.identifier's
            self.joints = JointsIdentifier(self, PARAMS)
            return
        self._dt = 1.0 / v['sample_rate']
        try:
            self.settings = loop_settings(v)
            self.front = make_front(self.settings, self._dt, guard_settings(v))
            self.model = self.front.model
            self.rls = make_identifier(self.settings, self._dt)
        except ValueError as error:
            raise ConfigurationError(str(error)) from None
        self._order = self.settings.laguerre_order
        for name, (part, attribute) in RETUNABLE.items():
            if part == 'identifier' and hasattr(self.rls, attribute):  # dead_zone: DF-RLS only
                self.on_change[name] = partial(setattr, self.rls, attribute)
        self.on_change['prediction_horizon'] = self._set_horizon
        self._message = Float64MultiArray(data=weights_data(self._order))
        self._message.layout.dim = [MultiArrayDimension(**weights_dimension(self._order))]
        self._message.layout.data_offset = WEIGHTS_OFFSET
        pack_weights(self._message.data, self.rls.weights)
        self._publisher = self.create_publisher(Float64MultiArray, WEIGHTS, SAMPLE_QOS)
        self.create_subscription(JointState, MEASUREMENT, self._on_sample, SAMPLE_QOS, raw=True)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self._last_stamp: int | None = None
        self.samples = 0
        self.ticks = 0
        self.refused = 0
        self.out_of_order = 0
        self._bad_reported = 0
        self.resets = 0
        self.forgetting_samples = 0
        self._error_sq = 0.0
        self._error_count = 0
        self._last_error = ''
        self.get_logger().info(describe(v['control_profile'], self.settings, self.model.period,
                                        self._dt))
        Diagnostics(self, self._report)

    def _set_horizon(self, value: int) -> None:
        """Keep Phi at this horizon (set it on the controller too: it is not followed)."""
        settings = replace(self.settings, prediction_horizon=value)
        constraint = sign_constraint(settings, self._dt, self.rls.initial_weights)
        if constraint is not None:
            self.rls.constrain(*constraint)
        self.settings = settings

    def _on_sample(self, data: bytes) -> None:
        sample = read_sample(data)  # raw: measurement.read_sample says why
        if sample is None:
            return
        sec, nanosec, position, effort = sample
        stamp_ns = nanoseconds(sec, nanosec)
        if stamp_ns == self._last_stamp:
            self._publisher.publish(self._message)  # a repeated sample: the same answer
            return
        if self._last_stamp is not None and stamp_ns < self._last_stamp:
            self.out_of_order += 1  # another publisher, or a plant restarted: see model_rate
        self._last_stamp = stamp_ns
        self.samples += 1
        model = self.model
        self.front.observe(stamp_ns, position, effort)
        if self.front.identify:
            self.ticks += 1
            try:
                overflow = self.rls.update_or_reset(model.state, model.output)
            except ValueError as error:
                self.refused += 1
                self._last_error = str(error)
            else:
                if overflow is not None:
                    self.resets += 1
                    self._last_error = str(overflow)
                prediction_error = self.rls.prediction_error
                self._error_sq += prediction_error * prediction_error
                self._error_count += 1
                if self.rls.forgot:
                    self.forgetting_samples += 1
            pack_weights(self._message.data, self.rls.weights)  # they change at ticks only
        pack_time(self._message.data, seconds(sec, nanosec))
        self._publisher.publish(self._message)

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response):
        self.rls.reset()
        pack_weights(self._message.data, self.rls.weights)
        self.resets += 1
        response.success = True
        response.message = 'identifier reset to its initial weights and covariance'
        self.get_logger().info(response.message)
        return response

    def _report(self):
        rms = math.sqrt(self._error_sq / self._error_count) if self._error_count else 0.0
        self._error_sq, self._error_count = 0.0, 0
        level, message = OK, 'identifying'
        if self.front.guard.fault:
            level, message = ERROR, f'sensor fault, not identifying: {self.front.guard.reason}'
        elif self.front.guard.bad_samples > self._bad_reported:
            self._bad_reported = self.front.guard.bad_samples
            level, message = WARN, f'bad samples skipped: {self.front.guard.reason}'
        if self.refused:
            level, message = WARN, f'{self.refused} samples refused: {self._last_error}'
        if self.resets:
            level = ERROR if 'overflowed' in self._last_error else level
            detail = f': {self._last_error}' if self._last_error else ''
            message = f'{self.resets} resets{detail}'
        weights = self.rls.weights
        values = {'samples': self.samples, 'model ticks': self.ticks,
                  'identification error rms m (last 1 s)': rms,
                  'forgetting share': self.forgetting_samples / max(self.ticks, 1),
                  'projections': self.rls.projections,
                  'projected share': self.rls.projections / max(self.ticks, 1),
                  'trace P': float(np.trace(self.rls.P)), 'refused samples': self.refused,
                  'resets': self.resets, 'forgetting factor': self.rls.forgetting,
                  'leakage': self.rls.leakage, 'outliers skipped': self.rls.outliers,
                  'bad samples': self.front.guard.bad_samples,
                  'sensor faults': self.front.guard.faults,
                  'out-of-order samples': self.out_of_order}
        values.update({f'c{i}': float(c) for i, c in enumerate(weights)})
        return level, message, values


def main(args: list[str] | None = None) -> int:
    """Run the identifier node."""
    return main_for(IdentifierNode, args)


if __name__ == '__main__':
    sys.exit(main())
