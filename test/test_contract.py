"""The raw CDR readers of contract (joint_state_first, float64_*) against rclpy's deserialiser."""

import math
import random

import numpy as np

from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from sma_laguerre_control.contract import (
    float64_data, float64_multiarray, header_stamp, joint_state_arrays, joint_state_first)
from sma_laguerre_control.nodes.measurement import (
    ClockBytes, JointStateBytes, read_reference, read_sample, read_weights)
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension, MultiArrayLayout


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


def test_the_joints_reader_gives_what_deserialising_gives_or_none():
    """joint_state_arrays: K positions and efforts in place, to the bit; None if not K of each."""
    rng = random.Random(13)
    read = 0
    for _ in range(2000):
        message = random_joint_state(rng)
        data = serialize_message(message)
        back = deserialize_message(data, JointState)
        k = rng.randrange(1, 4)
        positions, efforts = [math.nan] * k, [math.nan] * k
        got = joint_state_arrays(data, positions, efforts)
        if len(back.position) == k and len(back.effort) == k:
            read += 1
            assert got == (back.header.stamp.sec, back.header.stamp.nanosec)
            assert positions == list(back.position) and efforts == list(back.effort)
        else:
            assert got is None and all(math.isnan(v) for v in positions + efforts)
    assert read > 50  # both branches seen
    assert joint_state_arrays(b'\x00\x00\x00\x00garbage', [0.0], [0.0]) is None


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
    for cut in damaged(data, rng, 3000):
        joint_state_first(cut)  # None or four numbers, never an exception


def damaged(data, rng, count):
    """Yield ``count`` copies of the bytes cut short anywhere, up to 3 bytes changed in each."""
    for _ in range(count):
        cut = bytearray(data[:rng.randrange(0, len(data) + 1)])
        for _ in range(rng.randrange(0, 4)):
            if cut:
                cut[rng.randrange(len(cut))] = rng.randrange(256)
        yield bytes(cut)


def random_multiarray(rng):
    message = Float64MultiArray()
    for _ in range(rng.randrange(0, 4)):
        message.layout.dim.append(MultiArrayDimension(
            label='l' * rng.randrange(0, 9), size=rng.randrange(0, 2**32),
            stride=rng.randrange(0, 2**32)))
    message.layout.data_offset = rng.randrange(0, 2**32)
    message.data = [rng.uniform(-1e3, 1e3) for _ in range(rng.randrange(0, 9))]
    return message


def test_the_raw_float64_readers_give_what_deserialising_gives_to_the_bit():
    rng = random.Random(7)
    for _ in range(2000):
        message = random_multiarray(rng)
        data = serialize_message(message)
        back = deserialize_message(data, Float64MultiArray)
        got = float64_multiarray(data)
        assert got is not None
        assert got[0] == back.layout.data_offset
        assert list(got[1]) == list(back.data)
        value = rng.uniform(-1e3, 1e3)
        assert float64_data(serialize_message(Float64(data=value))) == value
    assert math.isnan(float64_data(serialize_message(Float64(data=math.nan))))


def test_what_the_raw_float64_readers_do_not_take_is_none():
    data = bytes(serialize_message(Float64MultiArray(data=[1.0, 2.0])))
    assert float64_multiarray(data) == (0, (1.0, 2.0))
    assert float64_multiarray(data[:-1]) is None  # truncated in the data
    assert float64_multiarray(b'\x00\x00' + data[2:]) is None  # big endian
    assert float64_multiarray(data[:4] + (2**31).to_bytes(4, 'little') + data[8:]) is None
    count = data[:12] + (2**30).to_bytes(4, 'little') + data[16:]  # a data count past the end
    assert float64_multiarray(count) is None
    one = bytes(serialize_message(Float64(data=1.5)))
    assert float64_data(one[:-1]) is None and float64_data(b'\x00\x00' + one[2:]) is None
    rng = random.Random(3)
    weights = bytes(serialize_message(Float64MultiArray(
        layout=MultiArrayLayout(dim=[MultiArrayDimension(label='w', size=3, stride=3)],
                                data_offset=1), data=[0.5, 1.0, 2.0, 3.0])))
    for cut in damaged(weights, rng, 3000):  # None or numbers, never an exception
        float64_multiarray(cut)
        float64_data(cut)


def test_the_controller_reads_references_and_weights_raw_as_deserialised():
    rng = random.Random(9)
    for _ in range(500):
        message = random_multiarray(rng)
        offset, data = read_weights(serialize_message(message))
        assert offset == message.layout.data_offset and list(data) == list(message.data)
    stamped = JointState(name=['reference'], position=[0.0015])
    stamped.header.stamp.sec, stamped.header.stamp.nanosec = 4, 2_000_000
    assert read_reference(serialize_message(stamped)) == (4, 2_000_000, 0.0015)
    stamped.position = [math.nan]
    sec, nanosec, value = read_reference(serialize_message(stamped))
    assert (sec, nanosec) == (4, 2_000_000) and math.isnan(value)  # NaN: refused downstream
    stamped.position = []
    assert read_reference(serialize_message(stamped)) is None  # no reference in it
    assert read_reference(b'\x00\x01\x00\x00garbage') is None
    assert read_weights(b'\x00\x01\x00\x00garbage') is None
    # big endian (no ROS 2 writer makes it, but CDR allows it): deserialised instead
    from rosbags.typesys import get_typestore, Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    types = store.types
    big = bytes(store.serialize_cdr(types['std_msgs/msg/Float64MultiArray'](
        layout=types['std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=1),
        data=np.array([0.25, 1.0, -2.0])), 'std_msgs/msg/Float64MultiArray',
        little_endian=False))
    assert float64_multiarray(big) is None
    offset, data = read_weights(big)
    assert offset == 1 and list(data) == [0.25, 1.0, -2.0]


def test_the_raw_writers_give_what_rclpy_serialises_to_the_bit():
    from rosgraph_msgs.msg import Clock
    rng = random.Random(4)
    for template in (JointState(name=['wire'], position=[0.0], velocity=[0.0], effort=[0.0]),
                     JointState(name=['reference'], position=[0.0]),
                     JointState(name=['slider', 'x'], position=[0.0, 1.0], effort=[0.0])):
        writer = JointStateBytes(template)
        for _ in range(300):
            sec, nanosec = rng.randrange(-2**31, 2**31), rng.randrange(0, 10**9)
            values = [rng.uniform(-1e3, 1e3) for _ in range(3)]
            message = JointState(name=list(template.name))
            message.header.stamp.sec, message.header.stamp.nanosec = sec, nanosec
            for field, value in zip(('position', 'velocity', 'effort'), values):
                old = list(getattr(template, field))
                setattr(message, field, [value] + old[1:] if old else [])
            assert writer.pack(sec, nanosec, *values) == bytes(serialize_message(message))
    clock = ClockBytes()
    for _ in range(300):
        message = Clock()
        message.clock.sec, message.clock.nanosec = rng.randrange(0, 2**31), rng.randrange(10**9)
        assert clock.pack(message.clock.sec, message.clock.nanosec) == bytes(
            serialize_message(message))


def test_packed_joints_are_what_rclpy_serialises():
    """JointStateBytes.pack_joints: K joints, the bytes of the message with those numbers."""
    rng = random.Random(14)
    names = ['thumb', 'index', 'middle', 'ring', 'little']
    template = JointState(name=names, position=[0.0] * 5, velocity=[0.0] * 5,
                          effort=[0.0] * 5)
    packer = JointStateBytes(template)
    assert packer.joints == 5
    for _ in range(200):
        message = JointState(name=names)
        message.header.stamp.sec = rng.randrange(0, 2**31)
        message.header.stamp.nanosec = rng.randrange(0, 10**9)
        message.position, message.velocity, message.effort = (
            [rng.uniform(-1.0, 1.0) for _ in range(5)] for _ in range(3))
        data = packer.pack_joints(message.header.stamp.sec, message.header.stamp.nanosec,
                                  message.position, message.velocity, message.effort)
        assert data == bytes(serialize_message(message))
