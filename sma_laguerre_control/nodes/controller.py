"""
The predictive controller: eq. 21 on every measurement, published as voltage_command.

Driven by joint_states, not by a timer: on sample k its model state takes the applied input
(``effort``) and the measurement, as the identifier's does. At a model tick (every sample with
the paper profile, every ``model_period`` with the robust one) it computes
``u = law.compute(y_r, y, l, C)`` with the latest reference and weights; between ticks it holds
the command, and it answers every sample. In lockstep it uses the weights identified from the
same sample (tagged with its time), as the offline loop does; it waits for them up to
``weights_timeout`` s. In realtime it uses the latest weights it has, without waiting. The law
and the model state are the offline loop's (``loop.make_model``, ``loop.make_law``), built from
the same ``LoopSettings`` (``settings.loop_settings``).

References: ``reference`` (std_msgs/Float64, from any tool) sets the reference from the sample
that follows its arrival. In lockstep, ``reference_stamped`` (sensor_msgs/JointState; the
reference_generator sends one per sample, stamped with the sample it is for) takes precedence:
once one has arrived, the controller also waits (up to ``weights_timeout``) for the stamped
reference of each sample and uses it, so a change takes effect at exactly the sample the
profile says, whatever the scheduling, and a lockstep run is repeatable. It waits from the
first sample if reference_stamped has a publisher then, else from the first stamped reference
it receives. If one does not come in time (the generator was stopped), it says so, counts a
stale reference and stops waiting until the next one arrives, so the run goes on. Without a
reference_generator nothing changes: the controller never waits for a reference nobody
stamps.

Safety: the command is always within [voltage_min, voltage_max]. A reference that is not
finite or lies outside [reference_min, reference_max] is refused with a warning and the last
valid one is kept. If no measurement arrives for ``measurement_timeout`` s (wall time), the
controller commands 0 V (clipped into the limits) and reports ERROR, and resumes when
measurements return. The watchdog is armed by the first measurement: before it, the
controller publishes nothing.
"""

from __future__ import annotations

import math
import sys
from time import monotonic

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray

from .common import (
    ConfigurationError, Diagnostics, ERROR, main_for, OK, Param, ParameterizedNode,
    read_weights, REFERENCE_QOS, SAMPLE_QOS, SHARED, stamp_nanoseconds, stamp_seconds,
    wall_timer, WARN)
from .settings import CONTROL_PROFILE, describe, loop_settings, MODEL, profile_defaults
from ..control import DEFAULT_PHI_MIN, LawStatus
from ..loop import initial_weights, make_law, make_model

PARAMS = (CONTROL_PROFILE,) + SHARED + MODEL + (
    Param('control_weight', 0.0, 'r of eq. 21 (paper: 0, 1e-4, 1e-2)', 0.0, 1e6),
    Param('voltage_min', 0.0, 'lower command limit, V (rig B: -3)', -48.0, 48.0),
    Param('voltage_max', 3.0, 'upper command limit, V', -48.0, 48.0),
    Param('reference_min', 0.0, 'lowest accepted reference, m', -1.0, 1.0),
    Param('reference_max', 5.5e-3, 'highest accepted reference, m', -1.0, 1.0),
    Param('initial_reference', 0.0, 'reference until one is received, m', -1.0, 1.0,
          read_only=True),
    Param('measurement_timeout', 0.5, 'watchdog: wall time without measurements, s', 0.01, 60.0),
    Param('weights_timeout', 0.5, 'lockstep: wall time to wait for the weights of a sample, s',
          0.001, 60.0),
    Param('phi_min', DEFAULT_PHI_MIN, 'guard: floor on |Phi|', 1e-30, 1.0, read_only=True),
    Param('hold_command', True, 'hold the command between model ticks; false: the law at every '
          'sample, from the latest measurement and the state of the last tick', read_only=True),
)
TIMED_RING = 64
"""Stamped references held ahead of the sample they are for (lockstep keeps this under 3)."""
COUNTED = tuple(int(flags) for flags in (
    LawStatus.SATURATED_LOW | LawStatus.SATURATED_HIGH, LawStatus.GUARDED,
    LawStatus.SIGN_VIOLATED, LawStatus.INVALID))
"""Status masks counted per sample, as ints: IntFlag arithmetic costs 10x more at 1 kHz."""


class ControllerNode(ParameterizedNode):
    """The predictive controller (see the module docstring)."""

    PARAMS = PARAMS

    def __init__(self) -> None:
        super().__init__('controller', PARAMS,
                         lambda v: profile_defaults(v['control_profile']))
        v = self.values
        self._dt = 1.0 / v['sample_rate']
        try:
            self.settings = loop_settings(v)
            self.model = make_model(self.settings, self._dt)
            self.law = make_law(self.settings, self.model, phi_min=v['phi_min'])
            prior = initial_weights(self.settings, self._dt)
        except ValueError as error:
            raise ConfigurationError(str(error)) from None
        try:
            self._set_band(v['reference_min'], v['reference_max'])
        except ValueError as error:
            raise ConfigurationError(str(error)) from None
        self.on_change.update({
            'prediction_horizon': lambda value: setattr(self.law, 'horizon', value),
            'control_weight': lambda value: setattr(self.law, 'r', value),
            'voltage_min': lambda value: self.law.set_limits(value, self.law.u_max),
            'voltage_max': lambda value: self.law.set_limits(self.law.u_min, value),
            'reference_min': lambda value: self._set_band(value, self._reference_max),
            'reference_max': lambda value: self._set_band(self._reference_min, value),
            'measurement_timeout': lambda value: None,
            'weights_timeout': lambda value: None,
        })
        self.weights = np.array(prior, dtype=float)  # until the identifier's arrive
        self._weights_stamp = math.nan
        self.reference = v['initial_reference']
        self.lockstep = v['time_mode'] == 'lockstep'
        self._command = Float64(data=self.law.safe_output)
        self._publisher = self.create_publisher(Float64, 'voltage_command', SAMPLE_QOS)
        self.create_subscription(JointState, 'joint_states', self._on_sample, SAMPLE_QOS)
        self.create_subscription(Float64MultiArray, 'laguerre_weights', self._on_weights,
                                 SAMPLE_QOS)
        self.create_subscription(Float64, 'reference', self._on_reference, REFERENCE_QOS)
        # Stamped references (lockstep): a ring of (sample time, value) not yet in force.
        self._timed = False
        self._timed_latest = -math.inf
        self._timed_stamps = np.zeros(TIMED_RING)
        self._timed_values = np.zeros(TIMED_RING)
        self._timed_head = 0  # next slot to write
        self._timed_tail = 0  # next slot to read
        self._timed_valid = v['initial_reference']
        if self.lockstep:
            self.create_subscription(JointState, 'reference_stamped', self._on_stamped_reference,
                                     SAMPLE_QOS)
        self._pending: tuple[float, bool, float] | None = None  # (stamp, tick, y) to answer
        self._hold = self.settings.hold_command
        self._pending_since = 0.0
        self._answered = math.nan
        self._previous_stamp = math.nan
        self._tripped = False
        self.samples = 0
        self.missed = 0
        self.stale_weights = 0
        self.stale_references = 0
        self.refused_references = 0
        self.watchdog_trips = 0
        self._counts = [0] * len(COUNTED)
        self._window = 0
        self._latency_max = 0.0
        self._latency_sum = 0.0
        self._received_at = monotonic()  # the watchdog counts from here until the first sample
        wall_timer(self, 0.05, self._watchdog)
        self.get_logger().info(describe(v['control_profile'], self.settings, self.model.period,
                                        self._dt))
        Diagnostics(self, self._report)

    def _set_band(self, low: float, high: float) -> None:
        if not low < high:
            raise ValueError('reference_min must be below reference_max')
        self._reference_min, self._reference_max = low, high

    # Inputs -------------------------------------------------------------------------------
    def _valid_reference(self, value: float) -> bool:
        low, high = self._reference_min, self._reference_max
        if low <= value <= high:  # NaN fails too
            return True
        self.refused_references += 1
        self.get_logger().warning(
            f'reference {value!r} m refused: not a number within [{low:g}, {high:g}] m; '
            f'keeping {self.reference:g} m', throttle_duration_sec=1.0)
        return False

    def _on_reference(self, message: Float64) -> None:
        if self._valid_reference(message.data):
            self.reference = message.data

    def _on_stamped_reference(self, message: JointState) -> None:
        if not len(message.position):
            return
        if self._valid_reference(message.position[0]):
            self._timed_valid = message.position[0]
        stamp = stamp_seconds(message.header.stamp)
        head = self._timed_head
        self._timed_stamps[head] = stamp
        self._timed_values[head] = self._timed_valid
        self._timed_head = (head + 1) % TIMED_RING
        if self._timed_head == self._timed_tail:  # full: drop the oldest
            self._timed_tail = (self._timed_tail + 1) % TIMED_RING
        self._timed = True
        if stamp > self._timed_latest:
            self._timed_latest = stamp
        if self._pending is not None and self._ready(self._pending[0]):
            self._compute()

    def _ready(self, stamp: float) -> bool:
        """Return True once the weights and (if stamped) the reference of a sample are in."""
        if self._weights_stamp != stamp:
            return False
        return not self._timed or self._timed_latest > stamp - 0.5 * self._dt

    def _take_reference(self, stamp: float) -> None:
        """Put in force the stamped references up to sample time ``stamp``."""
        if self._timed_latest <= stamp - 0.5 * self._dt:
            # Not in time (the generator stopped, or is far behind): stop waiting, so that a
            # lockstep run goes on at full speed with the last reference; the next stamped
            # reference re-arms the wait.
            self.stale_references += 1
            self._timed = False
            self.get_logger().warning(
                f'no stamped reference for t = {stamp:.3f} s within weights_timeout: keeping '
                f'{self.reference:g} m and no longer waiting for reference_stamped until it '
                'returns')
        limit = stamp + 0.5 * self._dt
        tail = self._timed_tail
        while tail != self._timed_head and self._timed_stamps[tail] < limit:
            self.reference = self._timed_values[tail]
            tail = (tail + 1) % TIMED_RING
        self._timed_tail = tail

    def _on_weights(self, message: Float64MultiArray) -> None:
        stamp, weights = read_weights(message)
        if len(weights) != self.weights.shape[0]:
            return
        for i, c in enumerate(weights):
            self.weights[i] = c
        self._weights_stamp = stamp
        if self._pending is not None and self._ready(self._pending[0]):
            self._compute()

    def _on_sample(self, message: JointState) -> None:
        stamp = stamp_seconds(message.header.stamp)
        self._received_at = monotonic()
        if self._tripped:
            self._tripped = False
            self.get_logger().info('measurements are back: control resumes')
        if stamp == self._answered:
            self._publisher.publish(self._command)  # a repeated sample: the same answer
            return
        if self._pending is not None and self._pending[0] == stamp:
            return  # still waiting for its weights
        if self._pending is not None:
            self._compute()  # a newer sample arrived: answer the old one with what we have
        if stamp - self._previous_stamp > 1.5 * self._dt:
            self.missed += int(round((stamp - self._previous_stamp) / self._dt)) - 1
        if self.lockstep and self._previous_stamp != self._previous_stamp:  # the first sample
            # A reference_generator in the graph: wait for its stamped reference from sample 0.
            self._timed = self._timed or self.count_publishers('reference_stamped') > 0
        self._previous_stamp = stamp
        tick = self.model.observe(stamp_nanoseconds(message.header.stamp), message.effort[0],
                                  message.position[0])
        self._pending = (stamp, tick, message.position[0])
        self._pending_since = self._received_at
        if not self.lockstep or self._ready(stamp):
            self._compute()

    def _compute(self) -> None:
        stamp, tick, measurement = self._pending
        self._pending = None
        if self._weights_stamp != stamp and self.lockstep:
            self.stale_weights += 1
        if self._timed:
            self._take_reference(stamp)
        model = self.model
        if tick:
            self._command.data = self.law.compute(self.reference, model.output, model.state,
                                                  self.weights)
        elif not self._hold:  # else the command is held between model ticks
            self._command.data = self.law.compute(self.reference, measurement, model.state,
                                                  self.weights)
        self._publisher.publish(self._command)
        self._answered = stamp
        self.samples += 1
        status = int(self.law.status)
        for i, flags in enumerate(COUNTED):
            if status & flags:
                self._counts[i] += 1
        self._window += 1
        latency = monotonic() - self._received_at
        self._latency_sum += latency
        if latency > self._latency_max:
            self._latency_max = latency

    def _watchdog(self) -> None:
        if self.samples == 0 and self._pending is None:
            return  # armed by the first measurement: before it, nothing is published
        now = monotonic()
        waited = now - self._pending_since
        if self._pending is not None and waited > self.values['weights_timeout']:
            self._compute()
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
        window = max(self._window, 1)
        saturated, guarded, violated, invalid = (c / window for c in self._counts)
        latency_mean = self._latency_sum / window
        values = {
            'phi': self.law.phi, 'sign condition (45) violated share': violated,
            'saturated share': saturated, 'guard share': guarded, 'invalid share': invalid,
            'missed samples': self.missed, 'stale weights': self.stale_weights,
            'stale references': self.stale_references,
            'latency mean s': latency_mean, 'latency max s': self._latency_max,
            'reference m': self.reference, 'command V': self._command.data,
            'refused references': self.refused_references, 'watchdog trips': self.watchdog_trips,
            'samples': self.samples, 'prediction horizon': self.law.horizon,
            'model period s': self.model.period,
            'control weight': self.law.r,
        }
        self._counts = [0] * len(COUNTED)
        self._window = 0
        self._latency_sum = 0.0
        self._latency_max = 0.0
        if self._tripped:
            return ERROR, 'no measurements: commanding the safe voltage', values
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
