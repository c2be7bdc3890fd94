"""
The predictive controller: eq. 21 on every measurement, published as voltage_command.

Driven by joint_states, not by a timer: on sample k its model state takes the applied input
(``effort``) and the measurement, as the identifier's does. At a model tick (every sample with
the paper profile, every ``model_period`` with the robust one) it computes
``u = law.compute(y_r, y, l, C)`` with the latest reference and weights; between ticks it holds
the command, and it answers every sample. Each sample first passes the sample guard
(``sample_guard``: the same one the identifier runs): a bad measurement holds the command, a
sensor fault commands the safe voltage until good samples return. In lockstep it uses the
weights identified from the same sample (tagged with its time), as the offline loop does, and
waits for them however long it takes: ``weights_timeout`` only makes it say, on the log and
on /diagnostics, that it is waiting and whether the identifier is still in the graph (a run
pauses; it never goes on with other weights). In realtime it uses the latest weights it has,
without waiting.

References: ``reference`` (std_msgs/Float64, from any tool) sets the reference from the sample
that follows its arrival. In lockstep, ``reference_stamped`` (sensor_msgs/JointState; the
reference_generator sends one per sample, stamped with the sample it is for) takes precedence:
once one has arrived, the controller also waits for the stamped reference of each sample and
uses it, so a change takes effect at exactly the sample the profile says, whatever the
scheduling and the load, and a lockstep run is repeatable. It waits from the first sample if
reference_stamped has a publisher then, else from the first stamped reference it receives. If
the generator stops, the run pauses, loudly (WARN, then ERROR once the generator has left the
graph), until it returns or the run is stopped. Without a reference_generator nothing changes:
the controller never waits for a reference nobody stamps.

The law, the model state and the guard are the offline loop's (``loop.make_front``,
``loop.make_law``), built from the same ``LoopSettings`` (``settings.loop_settings``) and
``GuardSettings`` (``settings.guard_settings``). Which sample is answered when, and what the
law did, are kept by ROS-free objects (``core.lockstep``: ``LockstepSync``, ``LawStatistics``);
this node does the messages, the parameters, the log, the watchdog and /diagnostics.

Safety: the command is always within [voltage_min, voltage_max]. A reference that is not
finite or lies outside [reference_min, reference_max] is refused with a warning and the last
valid one is kept. If no measurement arrives for ``measurement_timeout`` s (wall time), the
controller commands 0 V (clipped into the limits) and reports ERROR, and resumes when
measurements return (realtime only: in lockstep the simulated wire waits with the run, and a
command sent then would answer a sample with other data). The watchdog is armed by the
first measurement: before it, the controller publishes nothing.

With ``joints`` set (a hand), the node controls every joint at once: joint_commands in joint
order, references per joint by name on joint_references (``nodes.joints.controller``).
"""

from __future__ import annotations

from functools import partial
import math
import sys
from time import monotonic

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray

from .diagnostics import Diagnostics, ERROR, OK, WARN
from .joints.controller import JointsController
from .measurement import read_reference, read_sample, read_weights
from .parameters import ConfigurationError, ParameterizedNode
from .process import main_for, wall_timer
from .qos import REFERENCE_QOS, SAMPLE_QOS
from .schema import JOINTS, Param, SHARED
from .settings import (
    CONTROL_PROFILE, CONTROLLER, describe, GUARD, guard_settings, loop_settings, MODEL,
    profile_defaults)
from ..contract import (
    COMMAND, MEASUREMENT, nanoseconds, REFERENCE, REFERENCE_STAMPED, seconds,
    unpack_weights, WEIGHTS)
from ..core.control import DEFAULT_PHI_MIN
from ..core.lockstep import AWAITING_REFERENCE, AWAITING_WEIGHTS, LawStatistics, LockstepSync
from ..core.loop import act, make_front, make_law, prior_weights, RETUNABLE
from ..core.sample_guard import FAULT, GOOD

PARAMS = (CONTROL_PROFILE,) + SHARED + MODEL + GUARD + CONTROLLER + (
    Param('reference_min', 0.0, 'lowest accepted reference', -1.0, 1.0, unit='m'),
    Param('reference_max', 5.5e-3, 'highest accepted reference', -1.0, 1.0, unit='m'),
    Param('initial_reference', 0.0, 'reference until one is received', -1.0, 1.0,
          read_only=True, unit='m'),
    Param('measurement_timeout', 0.5, 'watchdog: wall time without measurements', 0.01, 60.0,
          unit='s'),
    Param('weights_timeout', 0.5, 'lockstep: wall time waited for the weights or the stamped '
          'reference of a sample before saying so (the wait goes on)', 0.001, 60.0, unit='s'),
    Param('phi_min', DEFAULT_PHI_MIN, 'guard: floor on |Phi|', 1e-30, 1.0, read_only=True),
    JOINTS,
)


def _limits_in_order(values) -> str | None:
    low, high = values['voltage_min'], values['voltage_max']
    if low < high:
        return None
    return f'voltage_min ({low:g} V) must be below voltage_max ({high:g} V)'


def _band_in_order(values) -> str | None:
    low, high = values['reference_min'], values['reference_max']
    if low < high:
        return None
    return f'reference_min ({low:g} m) must be below reference_max ({high:g} m)'


AWAITED = {AWAITING_WEIGHTS: (WEIGHTS, 'identifier'),
           AWAITING_REFERENCE: (REFERENCE_STAMPED, 'reference_generator')}
"""What a held sample may wait for (``LockstepSync.missing``): the topic and its publisher."""


class Pause:
    """
    Lockstep: what a held sample waits for, said once per change (the log, /diagnostics).

    ``waiting`` is '' while nothing waits, else what and from whom ("weights (identifier:
    slow)"); ``gone`` whether one of those nodes has left the graph (ERROR). The controllers
    of one joint and of several share it.
    """

    def __init__(self) -> None:
        self.waiting = ''
        self.gone = False

    def say(self, node: Node, sync: LockstepSync, stats: LawStatistics, stamp: float) -> None:
        """Say that a sample waits for its weights or reference (once per change); keep waiting."""
        missing = sync.missing()
        parts = []
        gone = False
        for what in missing:
            topic, publisher = AWAITED[what]
            publishers = node.count_publishers(topic)
            gone = gone or publishers == 0
            state = 'gone from the graph' if publishers == 0 else 'slow'
            parts.append(f'{what} ({publisher}: {state})')
        waiting = ', '.join(parts)
        if waiting == self.waiting:
            return
        if not self.waiting:
            if AWAITING_WEIGHTS in missing:
                stats.stale_weights += 1
            else:
                stats.stale_references += 1
        self.waiting = waiting
        self.gone = gone
        text = (f'lockstep paused at t = {stamp:.3f} s: waiting for the {waiting}; the sample '
                'goes on with its own data only')
        if gone:  # one call site per severity: rclpy refuses a change of it at one site
            node.get_logger().error(text, throttle_duration_sec=1.0)
        else:
            node.get_logger().warning(text, throttle_duration_sec=1.0)


class ControllerNode(ParameterizedNode):
    """The predictive controller (see the module docstring)."""

    PARAMS = PARAMS

    def __init__(self) -> None:
        super().__init__('controller', PARAMS,
                         lambda v: profile_defaults(v['control_profile']))
        v = self.values
        self.pause = Pause()
        if v['joints']:  # several joints: their work is nodes.joints.controller's
            self.joints = JointsController(self, PARAMS, self.pause)
            return
        self._dt = 1.0 / v['sample_rate']
        self.checks += [_limits_in_order, _band_in_order]
        self.check_values()
        try:
            self.settings = loop_settings(v)
            self.front = make_front(self.settings, self._dt, guard_settings(v))
            self.model = self.front.model
            self.guard = self.front.guard
            self.law = make_law(self.settings, self.model, phi_min=v['phi_min'])
            prior = prior_weights(self.settings, self._dt)
        except ValueError as error:
            raise ConfigurationError(str(error)) from None
        self._reference_min, self._reference_max = v['reference_min'], v['reference_max']
        self.on_change.update({
            name: partial(setattr, self.law, attribute)
            for name, (part, attribute) in RETUNABLE.items() if part == 'law'})
        self.on_change.update({
            'voltage_min': lambda value: self._apply_limits(),
            'voltage_max': lambda value: self._apply_limits(),
            'reference_min': lambda value: self._apply_band(),
            'reference_max': lambda value: self._apply_band(),
            'measurement_timeout': lambda value: None,
            'weights_timeout': lambda value: None,
        })
        self.weights = np.array(prior, dtype=float)  # until the identifier's arrive
        self.reference = v['initial_reference']
        self.lockstep = v['time_mode'] == 'lockstep'
        self._command = Float64(data=self.law.safe_output)
        self._publisher = self.create_publisher(Float64, COMMAND, SAMPLE_QOS)
        self.create_subscription(JointState, MEASUREMENT, self._on_sample, SAMPLE_QOS, raw=True)
        self.create_subscription(Float64MultiArray, WEIGHTS, self._on_weights, SAMPLE_QOS,
                                 raw=True)
        self.create_subscription(Float64, REFERENCE, self._on_reference, REFERENCE_QOS)
        # Which sample is answered when: its weights, its stamped reference (lockstep).
        self.sync = LockstepSync(self._dt)
        self._timed_valid = v['initial_reference']  # the last valid stamped reference
        if self.lockstep:
            self.create_subscription(JointState, REFERENCE_STAMPED, self._on_stamped_reference,
                                     SAMPLE_QOS, raw=True)
        self._pending_since = 0.0
        self._previous_stamp = math.nan
        self._tripped = False
        self._sensor_fault = False
        self._bad_reported = 0
        self.stats = LawStatistics()
        self.watchdog_trips = 0
        self._received_at = monotonic()  # the watchdog counts from here until the first sample
        wall_timer(self, 0.05, self._watchdog)
        self.get_logger().info(describe(v['control_profile'], self.settings, self.model.period,
                                        self._dt))
        Diagnostics(self, self._report)

    def _apply_limits(self) -> None:
        """Apply voltage_min and voltage_max (a batch, already checked on its merged values)."""
        self.law.set_limits(self.values['voltage_min'], self.values['voltage_max'])

    def _apply_band(self) -> None:
        self._reference_min = self.values['reference_min']
        self._reference_max = self.values['reference_max']

    # Inputs -------------------------------------------------------------------------------
    def _valid_reference(self, value: float) -> bool:
        low, high = self._reference_min, self._reference_max
        if low <= value <= high:  # NaN fails too
            return True
        self.stats.refused_references += 1
        self.get_logger().warning(
            f'reference {value!r} m refused: not a number within [{low:g}, {high:g}] m; '
            f'keeping {self.reference:g} m', throttle_duration_sec=1.0)
        return False

    def _on_reference(self, message: Float64) -> None:
        if self._valid_reference(message.data):
            self.reference = message.data

    def _on_stamped_reference(self, data: bytes) -> None:
        reference = read_reference(data)  # raw, as joint_states (measurement.py)
        if reference is None:
            return
        sec, nanosec, value = reference
        if self._valid_reference(value):
            self._timed_valid = value
        self.sync.add_reference(seconds(sec, nanosec), self._timed_valid)
        if self.sync.ready():
            self._compute()

    def _on_weights(self, data: bytes) -> None:
        array = read_weights(data)  # raw (measurement.py)
        if array is None:
            return
        stamp, weights = unpack_weights(*array)
        if len(weights) != self.weights.shape[0]:
            return
        for i, c in enumerate(weights):
            self.weights[i] = c
        self.sync.weights_arrived(stamp)
        if self.sync.ready():
            self._compute()

    def _on_sample(self, data: bytes) -> None:
        sample = read_sample(data)  # raw: measurement.read_sample says why
        if sample is None:
            return
        sec, nanosec, position, effort = sample
        stamp = seconds(sec, nanosec)
        self._received_at = monotonic()
        if self._tripped:
            self._tripped = False
            self.get_logger().info('measurements are back: control resumes')
        sync = self.sync
        if sync.repeated(stamp):
            self._publisher.publish(self._command)  # a repeated sample: the same answer
            return
        if sync.holds(stamp):
            return  # still waiting for its weights
        if stamp < self._previous_stamp:  # another publisher, or a plant restarted
            self.stats.out_of_order += 1  # judged by the guard as any sample (model_rate: a jump)
            self.get_logger().warning(
                f'sample t = {stamp:.6f} s is older than the last one ({self._previous_stamp:.6f}'
                ' s)', throttle_duration_sec=1.0)
        if sync.pending is not None:
            self.stats.stale_weights += 1  # a newer sample came first: answer the old one now
            self._compute()
        if self.lockstep and self._previous_stamp != self._previous_stamp:  # the first sample
            # A reference_generator in the graph: wait for its stamped reference from sample 0.
            sync.stamped = sync.stamped or self.count_publishers(REFERENCE_STAMPED) > 0
        self._previous_stamp = stamp
        action = self.front.observe(nanoseconds(sec, nanosec), position, effort)
        sync.hold(stamp, action, position)
        self._pending_since = self._received_at
        self.pause.waiting = ''
        if not self.lockstep or sync.ready():
            self._compute()

    def _compute(self) -> None:
        sync = self.sync
        stamp, action, measurement = sync.take()
        self.reference = sync.reference_at(stamp, self.reference)
        command = self._command
        command.data = act(action, self.law, self.reference, self.model, measurement,
                           self.weights, command.data)
        self._publisher.publish(command)
        status = self.law.status
        if self.guard.status != GOOD:
            self._guard_event()
        self.stats.count(status, monotonic() - self._received_at)

    def _guard_event(self) -> None:
        """Say what the sample guard did (bad samples and faults only: not the 1 kHz path)."""
        guard = self.guard
        if guard.status == FAULT:
            if not self._sensor_fault:
                self._sensor_fault = True
                self.get_logger().error(f'sensor fault: {guard.reason}; commanding '
                                        f'{self.law.safe_output:g} V until good samples return')
        else:
            self.get_logger().warning(f'bad sample held: {guard.reason}',
                                      throttle_duration_sec=1.0)

    def _watchdog(self) -> None:
        if self._sensor_fault and self.guard.status == GOOD:
            self._sensor_fault = False
            self.get_logger().info('sensor fault over: control resumes')
        pending = self.sync.pending
        if self.stats.samples == 0 and pending is None:
            return  # armed by the first measurement: before it, nothing is published
        now = monotonic()
        if pending is not None and now - self._pending_since > self.values['weights_timeout']:
            self.pause.say(self, self.sync, self.stats, pending[0])
        if self.lockstep:
            return  # the simulated wire waits with the run: a command now would answer a sample
        if now - self._received_at > self.values['measurement_timeout']:
            if not self._tripped:
                self._tripped = True
                self.watchdog_trips += 1
                self.get_logger().error(
                    f'no measurement for {self.values["measurement_timeout"]:g} s: commanding '
                    f'{self.law.safe_output:g} V')
            self._command.data = self.law.safe_output
            self._publisher.publish(self._command)

    # Diagnostics --------------------------------------------------------------------------
    def _report(self):
        stats = self.stats
        window = stats.window()
        violated, invalid = window.violated, window.invalid
        values = {
            'phi': self.law.phi, 'sign condition (45) violated share': violated,
            'saturated share': window.saturated, 'guard share': window.guarded,
            'invalid share': invalid,
            'missed samples': self.model.missed, 'stale weights': stats.stale_weights,
            'stale references': stats.stale_references,
            'latency mean s': window.latency_mean, 'latency max s': window.latency_max,
            'reference m': self.reference, 'command V': self._command.data,
            'refused references': stats.refused_references,
            'watchdog trips': self.watchdog_trips,
            'samples': stats.samples, 'prediction horizon': self.law.horizon,
            'model period s': self.model.period,
            'control weight': self.law.r,
            'voltage min V': self.law.u_min, 'voltage max V': self.law.u_max,
            'bad samples': self.guard.bad_samples, 'sensor faults': self.guard.faults,
            'stuck sensor faults': self.guard.stuck_faults,
            'out-of-order samples': stats.out_of_order,
        }
        if self.pause.waiting:
            values['waiting for'] = self.pause.waiting
        if self._tripped:
            return ERROR, 'no measurements: commanding the safe voltage', values
        if self._sensor_fault:
            return ERROR, f'sensor fault, commanding the safe voltage: {self.guard.reason}', values
        if self.pause.waiting:
            level = ERROR if self.pause.gone else WARN
            return level, f'lockstep paused: waiting for the {self.pause.waiting}', values
        if self.guard.bad_samples > self._bad_reported:
            self._bad_reported = self.guard.bad_samples
            return WARN, f'bad samples held: {self.guard.reason}', values
        if violated > 0.5:
            return WARN, 'identified gain has the wrong sign (condition 45)', values
        if invalid:
            return WARN, 'non-finite commands replaced by the safe voltage', values
        return OK, 'controlling', values


def main(args: list[str] | None = None) -> int:
    """Run the controller node."""
    return main_for(ControllerNode, args)


if __name__ == '__main__':
    sys.exit(main())
