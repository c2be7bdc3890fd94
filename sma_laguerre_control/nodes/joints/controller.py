"""
The controller of several joints: K predictive laws, one joint_commands message a sample.

The same work as the one-joint controller's (``nodes.controller``: its module docstring says
what and why), on arrays: each joint_states sample (K positions and efforts, read raw) passes
the batched front (a sample guard per joint, the K Laguerre states), and at a model tick the
batched law (``core.batch.BatchLaw``) computes every joint's command from the latest weights
of all joints (laguerre_weights: [t, C_0 .. C_(K-1)]) and references; between ticks each
command is held; a joint with a sensor fault gets its safe command while the others go on.
joint_commands (std_msgs/Float64MultiArray, dim ``joints``) carries the K commands in joint
order, every sample.

References: ``joint_references`` (sensor_msgs/JointState, from any tool) sets the joints it
names, each checked against its joint's [reference_min, reference_max] (a refused one is
said, and the joint keeps its reference); in lockstep ``reference_stamped`` (all K, stamped
with the sample they are for) takes precedence, as for one joint. The lockstep waits, the
watchdog and the refusals are the one-joint controller's.
"""

from __future__ import annotations

from time import monotonic
from typing import Any

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from .settings import Joints
from ..diagnostics import Diagnostics, ERROR, OK, WARN
from ..measurement import read_joints, read_weights
from ..parameters import ConfigurationError, ParameterizedNode
from ..process import wall_timer
from ..qos import REFERENCE_QOS, SAMPLE_QOS
from ...contract import (
    array_dimension, JOINT_COMMANDS, JOINT_REFERENCES, JOINTS_LABEL,
    MEASUREMENT, nanoseconds, REFERENCE_STAMPED, seconds, unpack_weights, WEIGHTS)
from ...core.joints import make_batch_front, make_batch_law
from ...core.lockstep import JointsStatistics, JointsSync
from ...core.loop import prior_weights
from ...core.sample_guard import FAULT, GOOD


class JointsController:
    """The controller node's work for K joints (see the module docstring)."""

    def __init__(self, node: ParameterizedNode, params: Any, pause: Any) -> None:
        self.node = node
        self.joints = Joints(node, params)
        v = node.values
        self.dt = dt = 1.0 / v['sample_rate']
        k = self.joints.k
        try:
            settings = self.joints.loop_settings()
            self.front = make_batch_front(settings, dt, self.joints.guard_settings())
            self.model = self.front.model
            self.law = make_batch_law(settings, self.model, phi_min=v['phi_min'])
            self.weights = np.stack([prior_weights(s, dt) for s in settings])
        except ValueError as error:
            raise ConfigurationError(str(error)) from None
        values = [self.joints.values(j) for j in range(k)]
        for name, value in zip(self.joints.names, values):
            if not value['voltage_min'] < value['voltage_max']:
                raise ConfigurationError(f'joint {name}: voltage_min ({value["voltage_min"]:g} '
                                         f'V) must be below voltage_max '
                                         f'({value["voltage_max"]:g} V)')
            if not value['reference_min'] < value['reference_max']:
                raise ConfigurationError(f'joint {name}: reference_min must be below '
                                         'reference_max')
        self._low = np.array([value['reference_min'] for value in values])
        self._high = np.array([value['reference_max'] for value in values])
        self.reference = np.array([value['initial_reference'] for value in values])
        self._timed_valid = self.reference.copy()
        self._index = {name: j for j, name in enumerate(self.joints.names)}
        self.lockstep = v['time_mode'] == 'lockstep'
        self.pause = pause
        self._command = self.law.safe_output.copy()
        self._message = Float64MultiArray(data=self._command.tolist())
        self._message.layout.dim = [MultiArrayDimension(**array_dimension(JOINTS_LABEL, k))]
        self._publisher = node.create_publisher(Float64MultiArray, JOINT_COMMANDS, SAMPLE_QOS)
        self._positions = [0.0] * k
        self._efforts = [0.0] * k
        self._stamped_positions = [0.0] * k
        self._y = np.zeros(k)
        self._u = np.zeros(k)
        self._valid = np.zeros(k, dtype=bool)
        self.sync = JointsSync(dt, k)
        self.stats = JointsStatistics(k)
        node.create_subscription(JointState, MEASUREMENT, self._on_sample, SAMPLE_QOS,
                                 raw=True)
        node.create_subscription(Float64MultiArray, WEIGHTS, self._on_weights, SAMPLE_QOS,
                                 raw=True)
        node.create_subscription(JointState, JOINT_REFERENCES, self._on_references,
                                 REFERENCE_QOS)
        if self.lockstep:
            node.create_subscription(JointState, REFERENCE_STAMPED, self._on_stamped,
                                     SAMPLE_QOS, raw=True)
        node.on_change.update({'prediction_horizon': lambda value: setattr(self.law, 'horizon',
                                                                           value),
                               'control_weight': lambda value: setattr(self.law, 'r', value),
                               'measurement_timeout': lambda value: None,
                               'weights_timeout': lambda value: None})
        self._pending_since = 0.0
        self._previous_stamp = float('nan')
        self._tripped = False
        self._faults = [False] * k
        self.watchdog_trips = 0
        self._received_at = monotonic()
        wall_timer(node, 0.05, self._watchdog)
        node.get_logger().info(f'{k} joints ({", ".join(self.joints.names)}): one batch of '
                               f'predictive laws, Hp = {self.law.horizon} model periods')
        Diagnostics(node, self._report, joints=self._joint_reports)

    # Inputs -------------------------------------------------------------------------------
    def _valid_references(self, values: np.ndarray) -> np.ndarray:
        """Return which references lie within their joint's band (NaN does not); say a refusal."""
        valid = self._valid
        np.logical_and(values >= self._low, values <= self._high, out=valid)
        if not valid.all():
            self.stats.refused_references += int(np.count_nonzero(~valid))
            bad = [name for name, ok in zip(self.joints.names, valid) if not ok]
            self.node.get_logger().warning(
                f'references refused for {", ".join(bad)}: not numbers within their bands; '
                'those joints keep theirs', throttle_duration_sec=1.0)
        return valid

    def _on_references(self, message: JointState) -> None:
        """Set the references of the joints the message names (a tool's, by name)."""
        values = self.reference.copy()
        for name, value in zip(message.name, message.position):
            j = self._index.get(name)
            if j is None:
                self.stats.refused_references += 1
                self.node.get_logger().warning(
                    f'joint_references names {name!r}, which is not one of the joints '
                    f'({", ".join(self.joints.names)})', throttle_duration_sec=1.0)
                continue
            values[j] = value
        valid = self._valid_references(values)
        np.copyto(self.reference, values, where=valid)

    def _on_stamped(self, data: bytes) -> None:
        stamp = read_joints(data, self._stamped_positions, None)
        if stamp is None:
            return
        values = np.asarray(self._stamped_positions)
        valid = self._valid_references(values)
        np.copyto(self._timed_valid, values, where=valid)
        self.sync.add_reference(seconds(*stamp), self._timed_valid)
        if self.sync.ready():
            self._compute()

    def _on_weights(self, data: bytes) -> None:
        array = read_weights(data)
        if array is None:
            return
        stamp, weights = unpack_weights(*array)
        flat = self.weights.reshape(-1)
        if len(weights) != flat.shape[0]:
            return
        flat[:] = weights
        self.sync.weights_arrived(stamp)
        if self.sync.ready():
            self._compute()

    def _on_sample(self, data: bytes) -> None:
        read = read_joints(data, self._positions, self._efforts)
        if read is None:
            return
        sec, nanosec = read
        stamp = seconds(sec, nanosec)
        self._received_at = monotonic()
        if self._tripped:
            self._tripped = False
            self.node.get_logger().info('measurements are back: control resumes')
        sync = self.sync
        if sync.repeated(stamp):
            self._publisher.publish(self._message)  # a repeated sample: the same answer
            return
        if sync.holds(stamp):
            return  # still waiting for its weights
        if stamp < self._previous_stamp:
            self.stats.out_of_order += 1
        if sync.pending is not None:
            self.stats.stale_weights += 1  # a newer sample came first: answer the old one now
            self._compute()
        if self.lockstep and self._previous_stamp != self._previous_stamp:  # the first sample
            sync.stamped = sync.stamped or self.node.count_publishers(REFERENCE_STAMPED) > 0
        self._previous_stamp = stamp
        y, u = self._y, self._u
        y[:] = self._positions
        u[:] = self._efforts
        action = self.front.observe(nanoseconds(sec, nanosec), y, u)
        sync.hold(stamp, action, y)
        self._pending_since = self._received_at
        self.pause.waiting = ''
        if not self.lockstep or sync.ready():
            self._compute()

    def _compute(self) -> None:
        sync = self.sync
        stamp = sync.take()[0]
        sync.references_at(stamp, self.reference)
        command = self._command
        self.law.act(sync.action, self.reference, self.model, sync.measurement, self.weights,
                     command, command)
        data = self._message.data
        for j in range(command.shape[0]):
            data[j] = command[j]
        self._publisher.publish(self._message)
        self.stats.count_joints(self.law.status, monotonic() - self._received_at)
        if self.front.bad:
            self._guard_events()

    def _guard_events(self) -> None:
        """Say what a joint's sample guard did (bad samples and faults: not the 1 kHz path)."""
        log = self.node.get_logger()
        for j, (name, guard) in enumerate(zip(self.joints.names, self.front.guards)):
            if guard.status == FAULT and not self._faults[j]:
                self._faults[j] = True
                log.error(f'{name}: sensor fault: {guard.reason}; commanding its safe voltage '
                          'until good samples return (the other joints go on)')
            elif guard.status != GOOD and guard.status != FAULT:
                log.warning(f'{name}: bad sample held: {guard.reason}',
                            throttle_duration_sec=1.0)

    def _watchdog(self) -> None:
        for j, guard in enumerate(self.front.guards):
            if self._faults[j] and guard.status == GOOD:
                self._faults[j] = False
                self.node.get_logger().info(f'{self.joints.names[j]}: sensor fault over: '
                                            'control resumes')
        pending = self.sync.pending
        if self.stats.samples == 0 and pending is None:
            return  # armed by the first measurement
        now = monotonic()
        values = self.node.values
        if pending is not None and now - self._pending_since > values['weights_timeout']:
            self.pause.say(self.node, self.sync, self.stats, pending[0])
        if self.lockstep:
            return
        if now - self._received_at > values['measurement_timeout']:
            if not self._tripped:
                self._tripped = True
                self.watchdog_trips += 1
                self.node.get_logger().error(
                    f'no measurement for {values["measurement_timeout"]:g} s: commanding the '
                    'safe voltage of every joint')
            np.copyto(self._command, self.law.safe_output)
            self._message.data = self._command.tolist()
            self._publisher.publish(self._message)

    # Diagnostics --------------------------------------------------------------------------
    def _report(self) -> tuple[Any, str, dict[str, Any]]:
        stats = self.stats
        self._shares = stats.joint_windows()  # before window(), which starts a new one
        window = stats.window()
        values: dict[str, Any] = {
            'joints': self.joints.k, 'samples': stats.samples,
            'missed samples': self.model.missed, 'stale weights': stats.stale_weights,
            'stale references': stats.stale_references,
            'latency mean s': window.latency_mean, 'latency max s': window.latency_max,
            'refused references': stats.refused_references,
            'watchdog trips': self.watchdog_trips, 'prediction horizon': self.law.horizon,
            'model period s': self.model.period, 'out-of-order samples': stats.out_of_order}
        faults = [name for name, fault in zip(self.joints.names, self._faults) if fault]
        if self.pause.waiting:
            values['waiting for'] = self.pause.waiting
        if self._tripped:
            return ERROR, 'no measurements: commanding the safe voltage', values
        if self.pause.waiting:
            level = ERROR if self.pause.gone else WARN
            return level, f'lockstep paused: waiting for the {self.pause.waiting}', values
        if faults:
            return ERROR, f'sensor fault, the safe voltage on {", ".join(faults)}', values
        return OK, f'controlling {self.joints.k} joints', values

    def _joint_reports(self) -> dict[str, tuple[Any, str, dict[str, Any]]]:
        shares = getattr(self, '_shares', np.zeros((self.joints.k, 4)))
        law = self.law
        reports: dict[str, tuple[Any, str, dict[str, Any]]] = {}
        for j, (name, guard) in enumerate(zip(self.joints.names, self.front.guards)):
            saturated, guarded, violated, invalid = (float(v) for v in shares[j])
            values: dict[str, Any] = {
                'phi': float(law.phi[j]), 'sign condition (45) violated share': violated,
                'saturated share': saturated, 'guard share': guarded, 'invalid share': invalid,
                'reference m': float(self.reference[j]), 'command V': float(self._command[j]),
                'voltage min V': float(law.u_min[j]), 'voltage max V': float(law.u_max[j]),
                'bad samples': guard.bad_samples, 'sensor faults': guard.faults,
                'stuck sensor faults': guard.stuck_faults}
            level, message = OK, 'controlling'
            if self._faults[j]:
                level, message = ERROR, f'sensor fault, the safe voltage: {guard.reason}'
            elif violated > 0.5:
                level, message = WARN, 'identified gain has the wrong sign (condition 45)'
            elif invalid:
                level, message = WARN, 'non-finite commands replaced by the safe voltage'
            reports[name] = (level, message, values)
        return reports
