# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""The JointState reader of aero_node against rclpy's own serialization:
real messages serialized by rclpy (through the rmw's type support), read back
by orni_aero.cdr."""

import random
import struct

import pytest

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros
from rclpy.serialization import serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from orni_aero.cdr import joint_position  # noqa: E402


def joint_state(rng: random.Random) -> JointState:
    """A JointState whose string and array lengths move every field's
    alignment: frame ids and names of 0..9 characters, 0..5 joints, arrays
    as long as the names or shorter."""
    n = rng.randint(0, 5)
    names = ["".join(rng.choice("abcxyz_") for _ in range(rng.randint(0, 9)))
             for _ in range(n)]
    msg = JointState(name=names, position=[rng.uniform(-2, 2) for _ in range(rng.randint(0, n))],
                     velocity=[rng.uniform(-9, 9) for _ in range(rng.randint(0, n))],
                     effort=[rng.uniform(-1, 1) for _ in range(rng.randint(0, n))])
    msg.header.frame_id = "f" * rng.randint(0, 9)
    msg.header.stamp.sec = rng.randint(0, 2**31 - 1)
    msg.header.stamp.nanosec = rng.randint(0, 999_999_999)
    return msg


def test_reads_stamp_and_position_of_every_layout():
    rng = random.Random(7)
    found = missing = 0
    for _ in range(2000):
        msg = joint_state(rng)
        buffer = serialize_message(msg)
        for joint in {*msg.name, "flap"}:
            sample = joint_position(buffer, joint.encode())
            assert (sample.sec, sample.nanosec) == (msg.header.stamp.sec,
                                                    msg.header.stamp.nanosec)
            index = msg.name.index(joint) if joint in msg.name else None
            if index is not None and index < len(msg.position):
                assert sample.position == msg.position[index]  # bit for bit
                found += 1
            else:
                assert sample.position is None
                missing += 1
    assert found > 1000 and missing > 1000  # both branches well exercised


def test_the_first_of_repeated_names_counts():
    msg = JointState(name=["flap", "flap"], position=[0.25, -0.5])
    assert joint_position(serialize_message(msg), b"flap").position == 0.25


def test_other_encodings_are_left_to_rclpy():
    buffer = bytearray(serialize_message(JointState(name=["flap"], position=[0.1])))
    buffer[1] = 0x00  # CDR big endian
    assert joint_position(bytes(buffer), b"flap") is None
    buffer[1] = 0x07  # XCDR2 little endian: 8-byte values aligned to 4
    assert joint_position(bytes(buffer), b"flap") is None


def test_truncated_buffers_are_errors_not_numbers():
    buffer = serialize_message(JointState(name=["left", "flap"], position=[0.1, 0.2]))
    for end in range(len(buffer) - 1):
        cut = buffer[:end]
        try:
            sample = joint_position(cut, b"flap")
        except ValueError:
            continue
        # Enough left to say what it says: only ever the true values.
        assert sample is None or sample.position in (None, 0.2)
    # The position itself cut off: an error, not a guess.
    end = buffer.index(struct.pack("<d", 0.2)) + 4
    with pytest.raises(ValueError):
        joint_position(buffer[:end], b"flap")


@pytest.mark.parametrize("frame", ["", "b", "base_link", "a" * 37])
def test_twist_and_imu_are_read_as_rclpy_serializes_them(frame):
    """TwistStamped and Imu serialized by rclpy (every frame length: each
    alignment of the doubles), read back: the stamp and every double."""
    from geometry_msgs.msg import TwistStamped
    from sensor_msgs.msg import Imu

    from orni_aero.cdr import IMU_DOUBLES, TWIST_DOUBLES, stamped_doubles
    rng = random.Random(len(frame))
    twist = TwistStamped()
    twist.header.stamp.sec, twist.header.stamp.nanosec = 1_700_000_123, 999_999_999
    twist.header.frame_id = frame
    values = [rng.uniform(-1e3, 1e3) for _ in range(6)]
    (twist.twist.linear.x, twist.twist.linear.y, twist.twist.linear.z,
     twist.twist.angular.x, twist.twist.angular.y, twist.twist.angular.z) = values
    assert stamped_doubles(serialize_message(twist), TWIST_DOUBLES) == (
        1_700_000_123, 999_999_999, tuple(values))
    imu = Imu()
    imu.header.stamp.sec, imu.header.stamp.nanosec = -5, 7
    imu.header.frame_id = frame
    q = [rng.uniform(-1, 1) for _ in range(4)]
    imu.orientation.x, imu.orientation.y, imu.orientation.z, imu.orientation.w = q
    imu.orientation_covariance = [rng.uniform(-1, 1) for _ in range(9)]
    imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = 1.0, 2.0, 3.0
    imu.angular_velocity_covariance[0] = -1.0
    imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = 0.1, 0.2, 9.8
    imu.linear_acceleration_covariance = [float(i) for i in range(9)]
    sec, nanosec, v = stamped_doubles(serialize_message(imu), IMU_DOUBLES)
    assert (sec, nanosec) == (-5, 7) and list(v[0:4]) == q
    assert list(v[4:13]) == list(imu.orientation_covariance)
    assert v[13:17] == (1.0, 2.0, 3.0, -1.0)
    assert v[25:28] == (0.1, 0.2, 9.8) and list(v[28:37]) == [float(i) for i in range(9)]
    with pytest.raises(ValueError):
        stamped_doubles(serialize_message(imu)[:-1], IMU_DOUBLES)
    assert stamped_doubles(b"\x00\x00" + serialize_message(imu)[2:], IMU_DOUBLES) is None


@pytest.mark.parametrize("frame", ["", "b", "base_link", "abc"])
def test_a_battery_state_is_read_and_written_as_rclpy_does(frame):
    """sensor_msgs/BatteryState: its voltage and current read from rclpy's
    bytes (cells and strings of any length after them), and the bytes
    written here deserialized by rclpy to the same values."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import BatteryState

    from orni_aero.cdr import battery_cdr, battery_values
    msg = BatteryState()
    msg.header.frame_id = frame
    msg.voltage, msg.current = 11.1, -2.5
    msg.cell_voltage = [3.7, 3.7, 3.7]
    msg.location, msg.serial_number = "bay 1", "A-17"
    voltage, current = battery_values(serialize_message(msg))
    assert voltage == pytest.approx(11.1, rel=1e-6) and current == pytest.approx(-2.5)
    back = deserialize_message(battery_cdr(3, 4, frame.encode(), 7.4, -1.25), BatteryState)
    assert (back.header.stamp.sec, back.header.stamp.nanosec, back.header.frame_id) == \
        (3, 4, frame)
    assert back.voltage == pytest.approx(7.4, rel=1e-6) and back.current == -1.25
    assert back.present and list(back.cell_voltage) == [] and back.location == ""
    with pytest.raises(ValueError):
        battery_values(serialize_message(msg)[:20])
