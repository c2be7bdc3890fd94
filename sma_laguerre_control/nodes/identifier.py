"""
The online identifier: DF-RLS (or exponential forgetting) on the Laguerre state.

On every joint_states sample k it drives the Laguerre filter with the input applied over the
last period (``effort``, in model units) and updates the weights with the measured
displacement: ``l_k = A l_(k-1) + B m(u_(k-1))``, ``C_k = update(l_k, y_k)``; then it publishes
C_k on laguerre_weights, tagged with the sample time. A sample it has already answered (a
lockstep repeat) is answered again with the same weights. ``~/reset`` (std_srvs/Trigger)
returns the identifier to its initial weights and covariance.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from .common import (
    ConfigurationError, Diagnostics, ERROR, main_for, OK, Param, ParameterizedNode, SAMPLE_QOS,
    SHARED, stamp_seconds, WARN, weights_layout)
from ..laguerre import LaguerreFilter
from ..loop import ALGORITHMS, LoopSettings, make_identifier
from ..model_input import ModelInput

PARAMS = SHARED + (
    Param('algorithm', 'directional', 'directional (DF-RLS, the paper) or exponential forgetting',
          choices=ALGORITHMS, read_only=True),
    Param('forgetting_factor', 0.5, 'lambda (paper: 0.5 for DF-RLS, 0.99 for exponential)',
          0.01, 1.0),
    Param('dead_zone', 1e-3, 'DF-RLS dead zone eta on the regressor norm (paper: 1e-3)',
          0.0, 1e3),
    Param('initial_covariance', 1e5, 'P(0) = p0 I (paper: 1e5)', 1e-6, 1e12, read_only=True),
    Param('initial_weights', [0.0],
          'c0 (N values); [0.0]: the documented default (1e-3 in c0[0], zeros elsewhere)',
          read_only=True),
)


class IdentifierNode(ParameterizedNode):
    """The online identifier (see the module docstring)."""

    PARAMS = PARAMS

    def __init__(self) -> None:
        super().__init__('identifier', PARAMS)
        v = self.values
        order = v['laguerre_order']
        c0 = v['initial_weights']
        settings = LoopSettings(pole=v['laguerre_pole'], order=order, algorithm=v['algorithm'],
                                forgetting=v['forgetting_factor'], dead_zone=v['dead_zone'],
                                p0=v['initial_covariance'],
                                c0=None if list(c0) == [0.0] else list(c0))
        try:
            self.rls = make_identifier(settings)
        except ValueError as error:
            raise ConfigurationError(str(error)) from None
        self.filter = LaguerreFilter(v['laguerre_pole'], order)
        self._order = order
        self.model_input = ModelInput.parse(v['model_input'])
        self.on_change['forgetting_factor'] = lambda value: setattr(self.rls, 'forgetting', value)
        if v['algorithm'] == 'directional':
            self.on_change['dead_zone'] = lambda value: setattr(self.rls, 'dead_zone', value)
        self._message = Float64MultiArray()
        weights_layout(self._message, order)
        self._publisher = self.create_publisher(Float64MultiArray, 'laguerre_weights', SAMPLE_QOS)
        self.create_subscription(JointState, 'joint_states', self._on_sample, SAMPLE_QOS)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self._last_stamp = math.nan
        self.samples = 0
        self.refused = 0
        self.resets = 0
        self.forgetting_samples = 0
        self._error_sq = 0.0
        self._error_count = 0
        self._last_error = ''
        Diagnostics(self, self._report)

    def _on_sample(self, message: JointState) -> None:
        stamp = stamp_seconds(message.header.stamp)
        if stamp == self._last_stamp:
            self._publisher.publish(self._message)  # a repeated sample: the same answer
            return
        self._last_stamp = stamp
        state = self.filter.advance(self.model_input.to_model(message.effort[0]))
        try:
            overflow = self.rls.update_or_reset(state, message.position[0])
        except ValueError as error:
            self.refused += 1
            self._last_error = str(error)
        else:
            if overflow is not None:
                self.resets += 1
                self._last_error = str(overflow)
        weights = self.rls.weights
        self.samples += 1
        error = self.rls.prediction_error
        self._error_sq += error * error
        self._error_count += 1
        if self.rls.forgot:
            self.forgetting_samples += 1
        data = self._message.data
        data[0] = stamp
        for i in range(self._order):
            data[i + 1] = weights[i]
        self._publisher.publish(self._message)

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response):
        self.rls.reset()
        self.resets += 1
        response.success = True
        response.message = 'identifier reset to its initial weights and covariance'
        self.get_logger().info(response.message)
        return response

    def _report(self):
        rms = math.sqrt(self._error_sq / self._error_count) if self._error_count else 0.0
        self._error_sq, self._error_count = 0.0, 0
        level, message = OK, 'identifying'
        if self.refused:
            level, message = WARN, f'{self.refused} samples refused: {self._last_error}'
        if self.resets:
            level = ERROR if 'overflowed' in self._last_error else level
            detail = f': {self._last_error}' if self._last_error else ''
            message = f'{self.resets} resets{detail}'
        weights = self.rls.weights
        values = {'samples': self.samples, 'identification error rms m (last 1 s)': rms,
                  'forgetting share': self.forgetting_samples / max(self.samples, 1),
                  'trace P': float(np.trace(self.rls.P)), 'refused samples': self.refused,
                  'resets': self.resets,
                  'forgetting factor': self.rls.forgetting}
        values.update({f'c{i}': float(c) for i, c in enumerate(weights)})
        return level, message, values


def main(args: list[str] | None = None) -> int:
    """Run the identifier node."""
    return main_for(IdentifierNode, args)


if __name__ == '__main__':
    sys.exit(main())
