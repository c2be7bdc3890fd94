"""
The reference generator: publishes a reference profile from sim/references on ``reference``.

The profile's clock is the plant's: time is the joint_states stamp minus the first one, so the
protocol follows the plant in either time mode, and starts when the plant does. On sample k it
publishes the value for sample k + 1, if it changed, so the controller applies a change at the
sample where the profile changes, as the offline loop does. The current value is also repeated
at 10 Hz of wall time, so that a subscriber that matched late (the controller's is volatile,
so that ``ros2 topic pub`` works too) gets it; the publisher offers transient local.

In lockstep it also publishes, on every sample k, ``reference_stamped`` (sensor_msgs/JointState:
header.stamp = the time of sample k + 1, position[0] = the reference for it, m). A Float64
carries no time, so whether a change published on sample k reaches the controller before or
after sample k + 1 is up to the scheduler; with the stamp, the controller waits for the
reference of each sample, and a lockstep run is the same every time.

Profiles: ``variable_steps`` (the paper-style protocol, default), ``sine``, ``chirp`` (a
logarithmic sweep, 0.01 to 0.2 Hz), any file of sim/references or a path; or a list of steps
given as ``levels`` with ``step_duration``. ``scale`` and ``offset`` adapt a protocol to a rig
(rig B: scaled and shifted so that both wires work).

With ``joints`` set (a hand), ``profile`` names a joints reference file and the node publishes
every joint's reference at once on joint_references (``nodes.joints.reference``).
"""

from __future__ import annotations

import math
import sys

from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from .diagnostics import Diagnostics, OK
from .joints.reference import JointsReferenceGenerator
from .measurement import JointStateBytes
from .parameters import ConfigurationError, ParameterizedNode
from .process import main_for, wall_timer
from .qos import LATCHED_QOS, SAMPLE_QOS
from .schema import JOINTS, Param, SHARED
from ..contract import (
    header_stamp, MEASUREMENT, nanoseconds, REFERENCE, REFERENCE_STAMPED, seconds)
from ..scenario.files import ScenarioError
from ..scenario.references import load_reference, ReferenceProfile

PARAMS = (
    Param('profile', 'variable_steps', 'reference profile in sim/references, or a path',
          read_only=True),
    Param('levels', [0.0], 'a list of step levels; overrides profile unless [0.0]',
          read_only=True, unit='m'),
    Param('step_duration', 30.0, 'duration of each step of levels', 1e-3, 1e5,
          read_only=True, unit='s'),
    Param('scale', 1.0, 'reference = scale * profile + offset', -100.0, 100.0, read_only=True),
    Param('offset', 0.0, 'reference = scale * profile + offset', -0.1, 0.1, read_only=True,
          unit='m'),
    JOINTS,
) + SHARED


class ReferenceGeneratorNode(ParameterizedNode):
    """Publish a reference profile, timed by the plant's samples."""

    PARAMS = PARAMS

    def __init__(self) -> None:
        super().__init__('reference_generator', PARAMS)
        v = self.values
        if v['joints']:  # several joints: their work is nodes.joints.reference's
            self.joints = JointsReferenceGenerator(self)
            return
        try:
            if list(v['levels']) != [0.0]:
                profile = ReferenceProfile('steps', levels=list(v['levels']),
                                           step_duration=v['step_duration'], name='levels')
            else:
                profile = load_reference(v['profile'])
        except ScenarioError as error:
            raise ConfigurationError(str(error)) from None
        self.profile = profile.scaled(v['scale'], v['offset'])
        self._dt = 1.0 / v['sample_rate']
        self._publisher = self.create_publisher(Float64, REFERENCE, LATCHED_QOS)
        # Raw: only the sample's stamp is needed, read from the CDR bytes (contract.header_stamp)
        # without deserialising the JointState at every sample.
        self.create_subscription(JointState, MEASUREMENT, self._on_sample, SAMPLE_QOS, raw=True)
        self._dt_ns = int(round(1e9 / v['sample_rate']))
        self._stamped: JointStateBytes | None = None  # what is published in lockstep mode
        if v['time_mode'] == 'lockstep':
            self._stamped = JointStateBytes(JointState(name=['reference'], position=[0.0]))
            self._stamped_publisher = self.create_publisher(
                JointState, REFERENCE_STAMPED, SAMPLE_QOS)
        self._start = math.nan
        self._message = Float64(data=self.profile.value(0.0))
        self._publisher.publish(self._message)
        # Repeat the current value at 10 Hz of wall time: a subscriber that matched after a
        # publication (volatile, as ros2 topic pub needs) still gets it; a repeat changes nothing.
        wall_timer(self, 0.1, lambda: self._publisher.publish(self._message))
        self.changes = 0
        self.elapsed = 0.0
        Diagnostics(self, self._report)
        self.get_logger().info(
            f'profile {self.profile.name} ({self.profile.profile}, {self.profile.duration:g} s)')

    def _on_sample(self, data: bytes) -> None:
        sec_nanosec = header_stamp(data)
        if sec_nanosec is None:  # not CDR: no sample a plant of this package published
            return
        sec, nanosec = sec_nanosec
        stamp = seconds(sec, nanosec)
        first = self._start != self._start  # NaN: the first sample starts the profile
        if first:
            self._start = stamp
        self.elapsed = stamp - self._start
        value = self.profile.value(self.elapsed + self._dt)
        stamped = self._stamped
        if stamped is not None:
            stamp_ns = nanoseconds(sec, nanosec)
            if first:  # the first sample's own reference, which nothing announced before it
                self._publish_stamped(stamped, stamp_ns, self.profile.value(0.0))
            self._publish_stamped(stamped, stamp_ns + self._dt_ns, value)
        if value != self._message.data:
            self._message.data = value
            self._publisher.publish(self._message)
            self.changes += 1

    def _publish_stamped(self, stamped: JointStateBytes, nanoseconds: int, value: float) -> None:
        sec, nanosec = divmod(nanoseconds, 1_000_000_000)
        # raw: the bytes rclpy would make of the message (measurement.py, tested to the bit)
        self._stamped_publisher.publish(stamped.pack(sec, nanosec, value, 0.0, 0.0))

    def _report(self):
        return OK, 'publishing', {'profile': self.profile.name, 'reference m': self._message.data,
                                  'profile time s': self.elapsed, 'changes': self.changes,
                                  'profile duration s': self.profile.duration}


def main(args: list[str] | None = None) -> int:
    """Run the reference generator node."""
    return main_for(ReferenceGeneratorNode, args)


if __name__ == '__main__':
    sys.exit(main())
