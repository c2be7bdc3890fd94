"""What the plant publishes per sample: joint_states, /clock (lockstep) and self_sensing."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMessage
from sensor_msgs.msg import JointState

from ..measurement import ClockBytes, JointStateBytes
from ..parameters import ConfigurationError
from ..qos import CLOCK_QOS, SAMPLE_QOS
from ...contract import CLOCK, MEASUREMENT, SELF_SENSING
from ...plant.self_sensing import load as load_self_sensing, SelfSensor
from ...resources import package_directory


def self_sensor(name: str, channels: int, dt: float) -> tuple[SelfSensor | None, str]:
    """
    Return the estimator of the ``self_sensing`` parameter and its file (None, '' if empty).

    Refused with the reason (exit 2): a rig of more than one wire, a calibration that cannot
    be read, or one made at another sample period.
    """
    if not name:
        return None, ''
    if channels != 1:
        raise ConfigurationError(f'self_sensing: rig A (one wire) only; this rig has {channels} '
                                 'wires')
    path = Path(name)
    if not path.suffix:  # a name: the shipped calibrations
        path = package_directory('sim', 'self_sensing') / 'self_sensing' / f'{name}.yaml'
    try:
        calibration = load_self_sensing(path)
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise ConfigurationError(f'self_sensing: {path}: {error}') from None
    if abs(calibration.sample_period - dt) > 1e-12:
        raise ConfigurationError(
            f'self_sensing: {path} was calibrated at {calibration.sample_period:g} s per '
            f'sample, the sample period is {dt:g} s')
    return SelfSensor(calibration), str(path)


class SampleOutput:
    """
    The plant's publishers of a sample: the same for every backend and time mode.

    ``joint_states`` and /clock go out raw: bytes serialised once with the numbers patched in
    (``measurement``; the bytes rclpy would make of the message, tested to the bit). The
    message object is kept up to date beside them, for a lockstep re-publication and for
    the stamp of self_sensing.
    """

    def __init__(self, node: Node, joint: str | Sequence[str], lockstep: bool,
                 sensor: SelfSensor | None) -> None:
        names = [joint] if isinstance(joint, str) else list(joint)
        self.message = JointState()
        self.message.name = names
        self.message.position = [0.0] * len(names)
        self.message.velocity = [0.0] * len(names)
        self.message.effort = [0.0] * len(names)
        self._bytes = JointStateBytes(self.message)
        self._last = b''
        """The bytes of the last sample of several joints (``publish_joints``)."""
        self._publisher = node.create_publisher(JointState, MEASUREMENT, SAMPLE_QOS)
        self._clock = ClockMessage()
        self._clock_bytes = ClockBytes()
        self._clock_publisher = (node.create_publisher(ClockMessage, CLOCK, CLOCK_QOS)
                                 if lockstep else None)
        self.sensor = sensor
        if sensor is not None:
            self._sensing = JointState()
            self._sensing.name = [joint]
            self._sensing.position = [0.0]
            self._sensing.effort = [0.0]
            self._sensing_publisher = node.create_publisher(JointState, SELF_SENSING,
                                                            SAMPLE_QOS)

    def publish(self, nanoseconds: int, position: float, velocity: float, effort: float,
                voltage: float, current: float) -> None:
        """
        Publish a sample: /clock first (lockstep), then joint_states, then self_sensing.

        ``voltage`` and ``current``: what the wire got over the period, as a board measures
        them, for the self-sensing estimate.
        """
        message = self.message
        sec, nanosec = divmod(nanoseconds, 1_000_000_000)
        stamp = message.header.stamp
        stamp.sec, stamp.nanosec = sec, nanosec
        if self._clock_publisher is not None:
            self._clock.clock = stamp
            self._clock_publisher.publish(self._clock_bytes.pack(sec, nanosec))
        message.position[0] = position
        message.velocity[0] = velocity
        message.effort[0] = effort
        self._publisher.publish(self._bytes.pack(sec, nanosec, position, velocity, effort))
        if self.sensor is not None:
            sensing = self._sensing
            sensing.position[0] = self.sensor.update(voltage, current)
            sensing.effort[0] = self.sensor.resistance
            sensing.header.stamp = stamp
            self._sensing_publisher.publish(sensing)

    def publish_joints(self, nanoseconds: int, positions: Sequence[float],
                       velocities: Sequence[float], efforts: Sequence[float]) -> None:
        """Publish a sample of several joints: /clock first (lockstep), then joint_states."""
        sec, nanosec = divmod(nanoseconds, 1_000_000_000)
        stamp = self.message.header.stamp
        stamp.sec, stamp.nanosec = sec, nanosec
        if self._clock_publisher is not None:
            self._clock.clock = stamp
            self._clock_publisher.publish(self._clock_bytes.pack(sec, nanosec))
        self._last = self._bytes.pack_joints(sec, nanosec, positions, velocities, efforts)
        self._publisher.publish(self._last)

    def republish(self) -> None:
        """Publish the last sample again (lockstep: a sample left unanswered)."""
        self._publisher.publish(self._last or self.message)
        if self._clock_publisher is not None:
            self._clock_publisher.publish(self._clock)
