"""
Messages taken and given raw: the numbers a 1 kHz path needs, without a message object.

*Decision*: at 1 kHz rclpy's conversion between Python message objects and C
(a Header, a Time, lists, the names' strings) cost more than the callbacks' own work. The
readers take the numbers from the CDR bytes, the writers patch them into bytes serialised
once; both are tested to the bit against rclpy's own serialisation (test_contract).
"""

from __future__ import annotations

from collections.abc import Sequence
import math
import struct
from typing import Any

from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ..contract import (
    float64_multiarray, joint_state_arrays, joint_state_first, joint_state_layout)

_STAMP = struct.Struct('<iI')
_DOUBLE = struct.Struct('<d')


def read_sample(data: bytes) -> tuple[int, int, float, float] | None:
    """
    Return (sec, nanosec, position[0], effort[0]) of a raw joint_states message (NaN if empty).

    *Decision*: the identifier and the controller subscribe raw and read these four numbers
    from the CDR bytes (``contract.joint_state_first``) instead of having rclpy build a
    JointState (a Header, a Time, three lists and the names' strings), twice per sample; to
    the bit the same numbers, in a fraction of the time (docs/benchmarks.md). What that reader
    does not take (big endian) is deserialised; None if even that fails (not a JointState).
    """
    first = joint_state_first(data)
    if first is not None:
        return first
    message = deserialised(data, JointState)
    if message is None:
        return None
    stamp = message.header.stamp
    return (stamp.sec, stamp.nanosec,
            message.position[0] if len(message.position) else math.nan,
            message.effort[0] if len(message.effort) else math.nan)


def read_reference(data: bytes) -> tuple[int, int, float] | None:
    """
    Return (sec, nanosec, position[0]) of a raw reference_stamped message; None if it has none.

    Read as ``read_sample`` reads joint_states; a NaN position is deserialised to tell an
    empty position (None: no reference in it) from a NaN one (which the controller refuses).
    """
    first = joint_state_first(data)
    if first is not None and first[2] == first[2]:
        return first[0], first[1], first[2]
    message = deserialised(data, JointState)
    if message is None or not len(message.position):
        return None
    return message.header.stamp.sec, message.header.stamp.nanosec, message.position[0]


def read_weights(data: bytes) -> tuple[int, Sequence[float]] | None:
    """
    Return (layout.data_offset, data) of a raw laguerre_weights message, or None.

    ``contract.float64_multiarray`` reads them (rclpy's Float64MultiArray builds the layout,
    its dimensions' strings and an array per message); what it does not take (big endian) is
    deserialised; None if even that fails.
    """
    array = float64_multiarray(data)
    if array is not None:
        return array
    message = deserialised(data, Float64MultiArray)
    if message is None:
        return None
    return message.layout.data_offset, message.data


def read_joints(data: bytes, positions: list[float],
                efforts: list[float] | None) -> tuple[int, int] | None:
    """
    Read a JointState of K joints into ``positions`` (and ``efforts``): its (sec, nanosec).

    Raw where it can (``contract.joint_state_arrays``, no allocation), else deserialised; None
    if it is not a message of ``len(positions)`` positions (and as many efforts).
    """
    stamp = joint_state_arrays(data, positions, efforts)
    if stamp is not None:
        return stamp
    message = deserialised(data, JointState)
    k = len(positions)
    if message is None or len(message.position) != k or (
            efforts is not None and len(message.effort) != k):
        return None
    positions[:] = message.position
    if efforts is not None:
        efforts[:] = message.effort
    return message.header.stamp.sec, message.header.stamp.nanosec


def deserialised(data: bytes, kind: Any) -> Any:
    """Return the message of type ``kind`` in the bytes, or None: they are no such message."""
    try:
        return deserialize_message(data, kind)
    except Exception:  # noqa: B902 (rclpy raises several kinds for bytes that are no message)
        return None


class JointStateBytes:
    """
    A JointState serialised once; ``pack`` writes a stamp and the first numbers into it.

    The template's names, frame_id and lengths stay; ``pack`` returns the bytes rclpy would
    serialise for the message with those numbers (what ``Publisher.publish`` sends raw).
    """

    def __init__(self, template: JointState) -> None:
        data = bytes(serialize_message(template))
        layout = joint_state_layout(data)
        if layout is None:  # rclpy serialises little endian: never
            raise ValueError('the JointState template does not serialise as little-endian CDR')
        self._buffer = bytearray(data)
        self._position, self._velocity, self._effort = layout
        self.joints = len(template.name)
        """How many joints the template names (``pack_joints`` writes that many of each)."""
        self._array = struct.Struct(f'<{self.joints}d')

    def pack(self, sec: int, nanosec: int, position: float, velocity: float,
             effort: float) -> bytes:
        """Return the message's bytes with this stamp and position, velocity, effort [0]."""
        buffer = self._buffer
        _STAMP.pack_into(buffer, 4, sec, nanosec)
        if self._position >= 0:
            _DOUBLE.pack_into(buffer, self._position, position)
        if self._velocity >= 0:
            _DOUBLE.pack_into(buffer, self._velocity, velocity)
        if self._effort >= 0:
            _DOUBLE.pack_into(buffer, self._effort, effort)
        return bytes(buffer)

    def pack_positions(self, sec: int, nanosec: int, positions: Sequence[float]) -> bytes:
        """Return the bytes with this stamp and the K positions (a template of positions only)."""
        buffer = self._buffer
        _STAMP.pack_into(buffer, 4, sec, nanosec)
        self._array.pack_into(buffer, self._position, *positions)
        return bytes(buffer)

    def pack_joints(self, sec: int, nanosec: int, positions: Sequence[float],
                    velocities: Sequence[float], efforts: Sequence[float]) -> bytes:
        """
        Return the message's bytes with this stamp and the K positions, velocities, efforts.

        For a template of K joints, each of position, velocity and effort K long (the
        template's values are overwritten; nothing else changes).
        """
        buffer = self._buffer
        array = self._array
        _STAMP.pack_into(buffer, 4, sec, nanosec)
        array.pack_into(buffer, self._position, *positions)
        array.pack_into(buffer, self._velocity, *velocities)
        array.pack_into(buffer, self._effort, *efforts)
        return bytes(buffer)


class ClockBytes:
    """A rosgraph_msgs/Clock as bytes: the encapsulation header, then int32 sec, uint32 nanosec."""

    def __init__(self) -> None:
        self._buffer = bytearray(b'\x00\x01\x00\x00' + bytes(8))

    def pack(self, sec: int, nanosec: int) -> bytes:
        """Return the Clock message of this time as CDR bytes."""
        _STAMP.pack_into(self._buffer, 4, sec, nanosec)
        return bytes(self._buffer)
