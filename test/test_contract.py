"""The raw joint_states reader (contract.joint_state_first) against rclpy's own deserialiser."""

import math
import random

from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from sma_laguerre_control.contract import header_stamp, joint_state_first
from sma_laguerre_control.nodes.measurement import read_sample


def random_joint_state(rng):
    message = JointState()
    message.header.stamp.sec = rng.randrange(-2**31, 2**31)
    message.header.stamp.nanosec = rng.randrange(0, 10**9)
    message.header.frame_id = 'f' * rng.randrange(0, 9)
    message.name = ['n' * rng.randrange(0, 7) for _ in range(rng.randrange(0, 4))]
    for field in ('position', 'velocity', 'effort'):
        setattr(message, field, [rng.uniform(-1e3, 1e3) for _ in range(rng.randrange(0, 4))])
    return message


def test_the_raw_reader_gives_what_deserialising_gives_to_the_bit():
    rng = random.Random(12)
    for _ in range(2000):
        message = random_joint_state(rng)
        data = serialize_message(message)
        got = joint_state_first(data)
        back = deserialize_message(data, JointState)
        assert got is not None
        sec, nanosec, position, effort = got
        assert (sec, nanosec) == (back.header.stamp.sec, back.header.stamp.nanosec)
        assert (sec, nanosec) == header_stamp(data)
        for value, values in ((position, back.position), (effort, back.effort)):
            if len(values):
                assert value == values[0] and math.copysign(1.0, value) == math.copysign(
                    1.0, values[0])
            else:
                assert math.isnan(value)
        assert read_sample(data) == got or math.isnan(position) or math.isnan(effort)


def test_what_the_raw_reader_does_not_take_is_none_and_read_sample_falls_back():
    message = JointState(name=['wire'], position=[0.002], effort=[1.5])
    message.header.stamp.sec = 3
    data = bytes(serialize_message(message))
    assert joint_state_first(data[:-12]) is None  # truncated in the effort (4 bytes of pad)
    assert joint_state_first(b'\x00\x00' + data[2:]) is None  # says big endian
    assert joint_state_first(b'') is None
    huge = data[:24] + (2**31).to_bytes(4, 'little') + data[28:]  # a name count past the end
    assert joint_state_first(huge) is None
    assert read_sample(data) == (3, 0, 0.002, 1.5)
    assert read_sample(b'\x00\x01\x00\x00garbage') is None  # not a JointState at all


def test_random_bytes_never_raise():
    rng = random.Random(5)
    data = bytes(serialize_message(JointState(name=['a'], position=[1.0], effort=[2.0])))
    for _ in range(3000):
        cut = bytearray(data[:rng.randrange(0, len(data) + 1)])
        for _ in range(rng.randrange(0, 4)):
            if cut:
                cut[rng.randrange(len(cut))] = rng.randrange(256)
        joint_state_first(bytes(cut))  # None or four numbers, never an exception
