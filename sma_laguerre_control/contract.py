"""
The message contract of the graph: topic names, their types, the weights layout, stamps.

ROS-free (no rclpy, no message classes): the nodes, the recorder's defaults and the bag
reader all take the names and the layouts from here, so that what is published is what is
recorded and what is analysed.

Topics (relative names, resolved in the node's namespace; docs/nodes.md, "Topics and QoS"):

========================  ==============================  ===================================
name                      type                            carries
========================  ==============================  ===================================
``joint_states``          sensor_msgs/msg/JointState      position[0] y (m), effort[0] applied
                                                          voltage (V), header.stamp sample time
``voltage_command``       std_msgs/msg/Float64            the controller's command u (V)
``voltage_left/right``    std_msgs/msg/Float64            rig B: the two wires' voltages (V)
``laguerre_weights``      std_msgs/msg/Float64MultiArray  [t, c_0 .. c_(N-1)] (see below)
``reference``             std_msgs/msg/Float64            the set point (m), from any tool
``reference_stamped``     sensor_msgs/msg/JointState      lockstep: the set point of a sample
``recorder/progress``     std_msgs/msg/Header             stamp of the last sample written
``self_sensing``          sensor_msgs/msg/JointState      rig A, optional: position[0] the
                                                          displacement estimated from the wire
                                                          resistance (m), effort[0] that
                                                          resistance R (ohm), the sample's stamp
========================  ==============================  ===================================

Several joints (a hand: the rig file's joints, the nodes' ``joints`` parameter) use the same
topics with K entries, and three of their own:

========================  ==============================  ===================================
name                      type                            carries
========================  ==============================  ===================================
``joint_states``          sensor_msgs/msg/JointState      name: the K joints in order;
                                                          position[k] y_k (m), velocity[k],
                                                          effort[k] the signed input applied
                                                          to joint k (V: right - left of a
                                                          pair)
``joint_commands``        std_msgs/msg/Float64MultiArray  the controller's K signed commands
                                                          (V), in joint order (dim ``joints``)
``wire_voltages``         std_msgs/msg/Float64MultiArray  the split's W wire voltages (V), in
                                                          wire order (dim ``wires``): each
                                                          joint's wires in joint order, a pair
                                                          left then right
``laguerre_weights``      std_msgs/msg/Float64MultiArray  [t, C_0 .. C_(K-1)], each C_k of N
                                                          weights (dims ``joints``, then
                                                          ``laguerre_weight``)
``joint_references``      sensor_msgs/msg/JointState      set points by joint name (m), from
                                                          any tool; unnamed joints keep theirs
``reference_stamped``     sensor_msgs/msg/JointState      lockstep: name the K joints,
                                                          position[k] joint k's set point
========================  ==============================  ===================================

Stamps are builtin_interfaces/Time; the model ticks count integer nanoseconds
(``stamp_nanoseconds``), criteria and logs use float seconds (``stamp_seconds``).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
import math
import struct
from typing import Any, Protocol

MEASUREMENT = 'joint_states'
COMMAND = 'voltage_command'
VOLTAGE_LEFT = 'voltage_left'
VOLTAGE_RIGHT = 'voltage_right'
WEIGHTS = 'laguerre_weights'
REFERENCE = 'reference'
REFERENCE_STAMPED = 'reference_stamped'
RECORDER_PROGRESS = 'recorder/progress'
SELF_SENSING = 'self_sensing'
JOINT_COMMANDS = 'joint_commands'
WIRE_VOLTAGES = 'wire_voltages'
JOINT_REFERENCES = 'joint_references'
PROGRESS = '~/progress'
"""The recorder's own name for it (private: recorder/progress for a node named recorder)."""
DIAGNOSTICS = '/diagnostics'
CLOCK = '/clock'

TYPES = {
    MEASUREMENT: 'sensor_msgs/msg/JointState',
    COMMAND: 'std_msgs/msg/Float64',
    VOLTAGE_LEFT: 'std_msgs/msg/Float64',
    VOLTAGE_RIGHT: 'std_msgs/msg/Float64',
    WEIGHTS: 'std_msgs/msg/Float64MultiArray',
    REFERENCE: 'std_msgs/msg/Float64',
    REFERENCE_STAMPED: 'sensor_msgs/msg/JointState',
    RECORDER_PROGRESS: 'std_msgs/msg/Header',
    SELF_SENSING: 'sensor_msgs/msg/JointState',
    JOINT_COMMANDS: 'std_msgs/msg/Float64MultiArray',
    WIRE_VOLTAGES: 'std_msgs/msg/Float64MultiArray',
    JOINT_REFERENCES: 'sensor_msgs/msg/JointState',
    DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
}
"""The message type of each topic, as rosbag2 names it."""

RECORDED = (REFERENCE, REFERENCE_STAMPED, MEASUREMENT, COMMAND, WEIGHTS, VOLTAGE_LEFT,
            VOLTAGE_RIGHT, SELF_SENSING, DIAGNOSTICS)
"""What the recorder records by default (one joint)."""
RECORDED_OPTIONAL = frozenset({REFERENCE_STAMPED, VOLTAGE_LEFT, VOLTAGE_RIGHT, SELF_SENSING})
"""Recorded topics a graph may lack (realtime runs, rig A) without the recorder warning."""
RECORDED_JOINTS = (JOINT_REFERENCES, REFERENCE_STAMPED, MEASUREMENT, JOINT_COMMANDS, WEIGHTS,
                   WIRE_VOLTAGES, DIAGNOSTICS)
"""What the recorder records for several joints (its ``joints`` parameter set)."""
RECORDED_JOINTS_OPTIONAL = frozenset({JOINT_REFERENCES, REFERENCE_STAMPED})
"""Of those, what a graph may lack (references from a tool only now and then; realtime)."""

WEIGHT_LABEL = 'laguerre_weight'
JOINTS_LABEL = 'joints'
"""The label of the joints' dimension in joint_commands and the weights of several joints."""
WIRES_LABEL = 'wires'
"""The label of the wires' dimension in wire_voltages."""
WEIGHTS_OFFSET = 1
"""
laguerre_weights: ``data = [t, c_0 .. c_(N-1)]``.

Float64MultiArray has no header, so ``layout.data_offset = 1`` skips one leading element,
which carries the time (s, the joint_states stamp) of the sample the weights were identified
from; dimension 0, labelled ``laguerre_weight``, holds the N weights. Generic consumers that
honour data_offset read the weights alone.
"""


class Time(Protocol):
    """A builtin_interfaces/Time, or anything with its two fields."""

    sec: int
    nanosec: int


def nanoseconds(sec: int, nanosec: int) -> int:
    """Return a stamp of sec and nanosec as integer nanoseconds, which model ticks use."""
    return sec * 1_000_000_000 + nanosec


def seconds(sec: int, nanosec: int) -> float:
    """Return a stamp's (sec, nanosec) as float seconds."""
    return sec + nanosec * 1e-9


def stamp_nanoseconds(stamp: Time) -> int:
    """Return a builtin_interfaces/Time as integer nanoseconds (``nanoseconds``)."""
    return nanoseconds(stamp.sec, stamp.nanosec)


def header_stamp(data: bytes) -> tuple[int, int] | None:
    """
    Return (sec, nanosec) of the header stamp that starts a CDR message, or None.

    The 4-byte encapsulation header (0x00 0x01: little endian, 0x00 0x00: big endian), then
    the message's first field, std_msgs/Header, whose first field is the stamp: int32 sec,
    uint32 nanosec, aligned already. For raw subscriptions that need only the stamp (the
    recorder, the reference_generator): no message is deserialised.
    """
    if len(data) < 12 or data[0] != 0 or data[1] not in (0, 1):
        return None
    return struct.unpack_from('<iI' if data[1] == 1 else '>iI', data, 4)


_UINT32 = struct.Struct('<I')
_DOUBLE = struct.Struct('<d')
_STAMP = struct.Struct('<iI')


def joint_state_first(data: bytes) -> tuple[int, int, float, float] | None:
    """
    Return (sec, nanosec, position[0], effort[0]) of a little-endian CDR JointState, or None.

    NaN for an empty position or effort, as the nodes read a message without one; None for
    what ``joint_state_layout`` does not read (the caller deserialises it instead). What this
    returns is what deserialising gives, to the bit (test_contract).
    """
    fields = joint_state_fields(data)
    if fields is None:
        return None
    at_position, _at_velocity, at_effort = fields[0]
    sec, nanosec = _STAMP.unpack_from(data, 4)
    return (sec, nanosec,
            _DOUBLE.unpack_from(data, at_position)[0] if at_position >= 0 else math.nan,
            _DOUBLE.unpack_from(data, at_effort)[0] if at_effort >= 0 else math.nan)


def joint_state_layout(data: bytes) -> tuple[int, int, int] | None:
    """
    Return the byte offsets of position[0], velocity[0] and effort[0] in a CDR JointState.

    -1 for an empty one; None for what ``joint_state_fields`` does not read.
    """
    fields = joint_state_fields(data)
    return None if fields is None else fields[0]


def joint_state_fields(data: bytes) -> tuple[tuple[int, int, int],
                                             tuple[int, int, int]] | None:
    """
    Return the byte offsets of position[0], velocity[0], effort[0] and their lengths.

    Offsets -1 for an empty sequence. The layout (XCDR1, aligned from the end of the 4-byte
    encapsulation header): the header's stamp (int32, uint32) and frame_id (uint32 length
    with the NUL, the bytes), the names (uint32 count, then a uint32 length and the bytes of
    each, each aligned to 4), then position, velocity and effort (a uint32 count aligned to 4,
    doubles aligned to 8). None for anything else (big endian, truncated, a count past the
    end). Read for each raw sample (``joint_state_first``, ``joint_state_arrays``) and once
    for a template (``JointStateBytes``).
    """
    if len(data) < 16 or data[0] != 0 or data[1] != 1:
        return None
    size = len(data) - 4  # ``at``: an offset into the body, which starts at byte 4
    try:
        at = 12 + _UINT32.unpack_from(data, 4 + 8)[0]  # past frame_id
        at = (at + 3) & ~3
        names = _UINT32.unpack_from(data, 4 + at)[0]
        at += 4
        if names > size:
            return None
        for _ in range(names):
            at = (at + 3) & ~3
            at += 4 + _UINT32.unpack_from(data, 4 + at)[0]
        offsets = [-1, -1, -1]
        counts = [0, 0, 0]
        for field in range(3):  # position, velocity, effort
            at = (at + 3) & ~3
            count = _UINT32.unpack_from(data, 4 + at)[0]
            at += 4
            counts[field] = count
            if count:
                at = (at + 7) & ~7
                offsets[field] = 4 + at
                at += 8 * count
    except struct.error:
        return None
    if at > size:
        return None
    return (offsets[0], offsets[1], offsets[2]), (counts[0], counts[1], counts[2])


def joint_state_arrays(data: bytes, positions: list[float],
                       efforts: list[float] | None) -> tuple[int, int] | None:
    """
    Read the K positions and efforts of a little-endian CDR JointState into the lists given.

    Return (sec, nanosec), or None if the message does not hold exactly ``len(positions)``
    positions and as many efforts, or is not what ``joint_state_fields`` reads: the caller
    deserialises it instead. ``efforts`` None: the positions only (reference_stamped holds no
    effort). The lists are filled in place (no allocation per sample); the values are what
    deserialising gives, to the bit (test_contract).
    """
    fields = joint_state_fields(data)
    if fields is None:
        return None
    (at_position, _, at_effort), (positions_count, _, efforts_count) = fields
    count = len(positions)
    if positions_count != count:
        return None
    if efforts is not None and (efforts_count != count or len(efforts) != count):
        return None
    for k in range(count):
        positions[k] = _DOUBLE.unpack_from(data, at_position + 8 * k)[0]
    if efforts is not None:
        for k in range(count):
            efforts[k] = _DOUBLE.unpack_from(data, at_effort + 8 * k)[0]
    sec, nanosec = _STAMP.unpack_from(data, 4)
    return sec, nanosec


def float64_data(data: bytes) -> float | None:
    """
    Return the value of a little-endian CDR std_msgs/Float64, or None (the caller deserialises).

    The encapsulation header, then the double at offset 0 of the body (aligned already).
    """
    if len(data) < 12 or data[0] != 0 or data[1] != 1:
        return None
    value: float = _DOUBLE.unpack_from(data, 4)[0]
    return value


def float64_multiarray(data: bytes) -> tuple[int, tuple[float, ...]] | None:
    """
    Return (layout.data_offset, data) of a little-endian CDR Float64MultiArray, or None.

    The layout: dim (uint32 count; each a label, uint32 length with the NUL and the bytes,
    then uint32 size and stride, aligned to 4), data_offset (uint32), then data (uint32 count
    aligned to 4, doubles aligned to 8), offsets from the end of the 4-byte encapsulation
    header. None for anything else (big endian, truncated, a count past the end): the caller
    deserialises it instead. What this returns is what deserialising gives, to the bit
    (test_contract).
    """
    if len(data) < 16 or data[0] != 0 or data[1] != 1:
        return None
    size = len(data) - 4
    try:
        dims = _UINT32.unpack_from(data, 4)[0]
        if dims > size:
            return None
        at = 4
        for _ in range(dims):
            at = (at + 3) & ~3
            at += 4 + _UINT32.unpack_from(data, 4 + at)[0]  # the label
            at = ((at + 3) & ~3) + 8  # size, stride
        at = (at + 3) & ~3
        offset = _UINT32.unpack_from(data, 4 + at)[0]
        count = _UINT32.unpack_from(data, 8 + at)[0]
        at += 8
        if count:
            at = (at + 7) & ~7
            if at + 8 * count > size:
                return None
            values = struct.unpack_from(f'<{count}d', data, 4 + at)
            at += 8 * count
        else:
            values = ()
    except struct.error:
        return None
    if at > size:
        return None
    return offset, values


def stamp_seconds(stamp: Time) -> float:
    """Return a builtin_interfaces/Time as float seconds (``seconds``)."""
    return seconds(stamp.sec, stamp.nanosec)


def weights_dimension(order: int) -> dict[str, Any]:
    """Return the fields of the one MultiArrayDimension of laguerre_weights with N weights."""
    return {'label': WEIGHT_LABEL, 'size': order, 'stride': order}


def weights_dimensions(joints: int, order: int) -> list[dict[str, Any]]:
    """
    Return the MultiArrayDimensions of laguerre_weights for K joints of N weights each.

    One joint: today's single dimension (``weights_dimension``). Several: ``joints`` (size K,
    stride K N), then ``laguerre_weight`` (size N, stride N): the data after the time are
    C_0 .. C_(K-1), row after row.
    """
    if joints == 1:
        return [weights_dimension(order)]
    return [{'label': JOINTS_LABEL, 'size': joints, 'stride': joints * order},
            {'label': WEIGHT_LABEL, 'size': order, 'stride': order}]


def array_dimension(label: str, size: int) -> dict[str, Any]:
    """Return the one MultiArrayDimension of joint_commands (joints) or wire_voltages (wires)."""
    return {'label': label, 'size': size, 'stride': size}


def weights_data(order: int) -> list[float]:
    """Return the data of a laguerre_weights message with N weights, all zero, time zero."""
    return [0.0] * (WEIGHTS_OFFSET + order)


def pack_weights(data: list[float], weights: Iterable[float]) -> None:
    """Write the weights into a message's data, in place (no allocation at 1 kHz)."""
    for i, c in enumerate(weights):
        data[WEIGHTS_OFFSET + i] = c


def pack_time(data: list[float], time: float) -> None:
    """Write the sample time (s) the weights were identified from into a message's data."""
    data[0] = time


def unpack_weights(data_offset: int, data: Sequence[float]) -> tuple[float, Sequence[float]]:
    """
    Return (sample time s, weights) of a laguerre_weights message's layout offset and data.

    A message without the time (data_offset 0, from another publisher) has time NaN.
    """
    time = float(data[0]) if data_offset >= WEIGHTS_OFFSET else math.nan
    return time, data[data_offset:]
