"""joint_states taken raw: the sample's stamp, position and effort without a JointState object."""

from __future__ import annotations

import math

from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from ..contract import joint_state_first


def read_sample(data: bytes) -> tuple[int, int, float, float] | None:
    """
    Return (sec, nanosec, position[0], effort[0]) of a raw joint_states message (NaN if empty).

    *Decision* (issue 12): the identifier and the controller subscribe raw and read these four
    numbers from the CDR bytes (``contract.joint_state_first``, 4 us here) instead of having
    rclpy build a JointState (28 us: a Header, a Time, three lists and the names' strings),
    twice per sample; to the bit the same numbers. What that reader does not take (big
    endian) is deserialised as before; None if even that fails (not a JointState).
    """
    first = joint_state_first(data)
    if first is not None:
        return first
    try:
        message = deserialize_message(data, JointState)
    except Exception:  # noqa: B902 (rclpy raises several kinds for bytes that are no message)
        return None
    stamp = message.header.stamp
    return (stamp.sec, stamp.nanosec,
            message.position[0] if len(message.position) else math.nan,
            message.effort[0] if len(message.effort) else math.nan)
