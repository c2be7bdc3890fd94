"""
The identifier of several joints: K DF-RLS estimates, updated together, one message a sample.

On every joint_states sample (K positions and efforts, read raw) the batched front
(``core.batch.BatchFront``: a sample guard per joint and the K Laguerre states) takes the
sample; at a model tick the identifier updates the joints whose period was clean
(``core.batch.BatchIdentifier``), each projected and leaked as one joint's is. The weights of
every joint go out on laguerre_weights at every sample: [t, C_0 .. C_(K-1)] with the dims
``joints`` and ``laguerre_weight`` (``contract.weights_dimensions``). A lockstep repeat is
answered again with the same weights; ``~/reset`` resets every joint.
"""

from __future__ import annotations

from functools import partial
import math
from typing import Any

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from std_srvs.srv import Trigger

from .settings import Joints
from ..diagnostics import Diagnostics, ERROR, OK, WARN
from ..measurement import read_joints
from ..parameters import ConfigurationError, ParameterizedNode
from ..qos import SAMPLE_QOS
from ...contract import (
    MEASUREMENT, nanoseconds, seconds, WEIGHTS, weights_dimensions,
    WEIGHTS_OFFSET)
from ...core.joints import make_batch_front, make_batch_identifier


class JointsIdentifier:
    """The identifier node's work for K joints (see the module docstring)."""

    def __init__(self, node: ParameterizedNode, params: Any) -> None:
        self.node = node
        self.joints = Joints(node, params)
        dt = 1.0 / node.values['sample_rate']
        try:
            settings = self.joints.loop_settings()
            self.front = make_batch_front(settings, dt, self.joints.guard_settings())
            self.rls = make_batch_identifier(settings, dt)
        except ValueError as error:
            raise ConfigurationError(str(error)) from None
        self.model = self.front.model
        k, n = self.joints.k, settings[0].laguerre_order
        self._identify = np.array([s.identify for s in settings], dtype=bool)
        self._mask = np.zeros(k, dtype=bool)
        self._positions = [0.0] * k
        self._efforts = [0.0] * k
        self._y = np.zeros(k)
        self._u = np.zeros(k)
        self._message = Float64MultiArray(data=[0.0] * (WEIGHTS_OFFSET + k * n))
        self._message.layout.dim = [MultiArrayDimension(**d)
                                    for d in weights_dimensions(k, n)]
        self._message.layout.data_offset = WEIGHTS_OFFSET
        self._pack()
        self._publisher = node.create_publisher(Float64MultiArray, WEIGHTS, SAMPLE_QOS)
        node.create_subscription(JointState, MEASUREMENT, self._on_sample, SAMPLE_QOS,
                                 raw=True)
        node.create_service(Trigger, '~/reset', self._on_reset)
        for name in ('forgetting_factor', 'leakage', 'dead_zone'):
            node.on_change[name] = partial(setattr, self.rls,
                                           {'forgetting_factor': 'forgetting'}.get(name, name))
        self._last_stamp: int | None = None
        self.samples = 0
        self.ticks = 0
        self.refused = 0
        self.out_of_order = 0
        self.resets = 0
        self._error_sq = np.zeros(k)
        self._square = np.zeros(k)  # a tick's squared errors (no allocation per tick)
        self._error_count = 0
        node.get_logger().info(
            f'{k} joints ({", ".join(self.joints.names)}): one batch of DF-RLS estimates, '
            f'N = {n}, a model period of {self.model.period:g} s')
        Diagnostics(node, self._report, joints=self._joint_reports)

    def _pack(self) -> None:
        """Write every joint's weights into the message (they change at ticks only)."""
        data = self._message.data
        flat = self.rls.weights.reshape(-1)
        for i in range(flat.shape[0]):
            data[WEIGHTS_OFFSET + i] = flat[i]

    def _on_sample(self, data: bytes) -> None:
        stamp = read_joints(data, self._positions, self._efforts)
        if stamp is None:
            self.refused += 1  # not a sample of these K joints
            return
        sec, nanosec = stamp
        stamp_ns = nanoseconds(sec, nanosec)
        if stamp_ns == self._last_stamp:
            self._publisher.publish(self._message)  # a repeated sample: the same answer
            return
        if self._last_stamp is not None and stamp_ns < self._last_stamp:
            self.out_of_order += 1
        self._last_stamp = stamp_ns
        self.samples += 1
        y, u = self._y, self._u
        y[:] = self._positions
        u[:] = self._efforts
        front = self.front
        front.observe(stamp_ns, y, u)
        if front.tick:
            mask = self._mask
            np.logical_and(front.identify, self._identify, out=mask)
            if mask.any():
                self.ticks += 1
                rls = self.rls
                rls.update(self.model.state, self.model.output, mask)
                error = rls.prediction_error
                np.multiply(error, error, out=self._square)
                np.add(self._error_sq, self._square, out=self._error_sq, where=mask)
                self._error_count += 1
                self._pack()
        self._message.data[0] = seconds(sec, nanosec)
        self._publisher.publish(self._message)

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Any:
        self.rls.reset()
        self._pack()
        self.resets += 1
        response.success = True
        response.message = (f'identifier reset: the {self.joints.k} joints to their initial '
                            'weights and covariance')
        self.node.get_logger().info(response.message)
        return response

    def _report(self) -> tuple[Any, str, dict[str, Any]]:
        rls, guards = self.rls, self.front.guards
        faults = [name for name, guard in zip(self.joints.names, guards) if guard.fault]
        level, message = OK, f'identifying {self.joints.k} joints'
        if faults:
            level, message = ERROR, f'sensor fault, not identifying: {", ".join(faults)}'
        elif self.refused:
            level, message = WARN, f'{self.refused} samples refused (not these joints)'
        values = {'samples': self.samples, 'model ticks': self.ticks, 'joints': self.joints.k,
                  'projections': int(rls.projections.sum()),
                  'outliers skipped': int(rls.outliers.sum()),
                  'resets': self.resets + int(rls.resets.sum()),
                  'refused samples': self.refused, 'out-of-order samples': self.out_of_order,
                  'forgetting factor': rls.forgetting, 'leakage': rls.leakage}
        return level, message, values

    def _joint_reports(self) -> dict[str, tuple[Any, str, dict[str, Any]]]:
        rls = self.rls
        count = max(self._error_count, 1)
        rms = np.sqrt(self._error_sq / count)
        self._error_sq.fill(0.0)
        self._error_count = 0
        reports: dict[str, tuple[Any, str, dict[str, Any]]] = {}
        for k, (name, guard) in enumerate(zip(self.joints.names, self.front.guards)):
            level, message = OK, 'identifying'
            if guard.fault:
                level, message = ERROR, f'sensor fault, not identifying: {guard.reason}'
            elif rls.reasons[k]:
                level, message = WARN, rls.reasons[k]
            values: dict[str, Any] = {
                'identification error rms m (last 1 s)': float(rms[k]),
                'projections': int(rls.projections[k]), 'outliers skipped': int(rls.outliers[k]),
                'resets': int(rls.resets[k]), 'refused updates': int(rls.refusals[k]),
                'bad samples': guard.bad_samples, 'sensor faults': guard.faults,
                'trace P': float(np.trace(rls.P[k]))}
            values.update({f'c{i}': float(c) for i, c in enumerate(rls.weights[k])})
            if not math.isfinite(values['trace P']):
                level, message = ERROR, 'the covariance is no longer finite'
            reports[name] = (level, message, values)
        return reports
