# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""ROS messages as plain little-endian CDR (XCDR1, what rmw_fastrtps sends),
read and written without rclpy's conversion of a Python message to C and
back: the flap angle read straight from a serialized sensor_msgs/JointState,
and the per-sample messages aero_node publishes and a replay's bag records
packed straight into bytes (``Publisher.publish`` takes bytes as they are).
No ROS here.

The flap angle read straight from a serialized sensor_msgs/JointState.

aero_node takes its 500 Hz flap samples serialized (rclpy's raw take) and
reads the stamp and one joint's position here, instead of having rclpy build
a Python JointState (header, time, name list, three arrays) for every sample,
which costs several times more (docs/benchmarks.md has the figures).

Only the plain little-endian CDR encoding (XCDR1, what rmw_fastrtps sends
for ROS messages) is read here; for any other encoding :func:`joint_position`
returns None and the caller deserializes the message with rclpy. Layout
(OMG CDR: each primitive aligned to its size, counted from the end of the
4-byte encapsulation header; a string is a uint32 length that includes the
terminating NUL, then its bytes)::

    int32 sec, uint32 nanosec, string frame_id,
    sequence<string> name, sequence<double> position, velocity, effort
"""

from __future__ import annotations

import math
import struct

#: Encapsulation identifier of plain CDR, little endian (OMG DDS-XTypes 7.6.3.1.2).
CDR_LE = b"\x00\x01"
_HEADER = 4  # encapsulation identifier and options
_STAMP = struct.Struct("<iII")  # sec, nanosec, then the frame_id length
_UINT32 = struct.Struct("<I")
_DOUBLE = struct.Struct("<d")


class JointSample:
    """What aero_node needs of one JointState: its stamp and one position."""

    __slots__ = ("sec", "nanosec", "position")

    def __init__(self, sec: int, nanosec: int, position: float | None):
        self.sec, self.nanosec, self.position = sec, nanosec, position


def joint_position(buffer: bytes, joint: bytes) -> JointSample | None:
    """The stamp of a serialized JointState and the position of ``joint``
    (UTF-8 bytes), None as position when the message lacks that joint or its
    position. None altogether when the buffer is not little-endian XCDR1.

    Raises ValueError when the buffer ends before the fields it announces."""
    if buffer[:2] != CDR_LE:
        return None
    try:
        sec, nanosec, length = _STAMP.unpack_from(buffer, _HEADER)
        offset = 12 + length                  # after frame_id (offsets from the header)
        offset += -offset % 4
        (count,) = _UINT32.unpack_from(buffer, _HEADER + offset)
        offset += 4
        index = None
        for i in range(count):
            offset += -offset % 4
            (length,) = _UINT32.unpack_from(buffer, _HEADER + offset)
            start = _HEADER + offset + 4
            if index is None and buffer[start:start + length].rstrip(b"\0") == joint:
                index = i
            offset += 4 + length
        if offset + _HEADER > len(buffer):
            raise ValueError("a joint name runs past the end of the message")
        offset += -offset % 4
        (n_positions,) = _UINT32.unpack_from(buffer, _HEADER + offset)
        offset += 4
        offset += -offset % 8
        if index is None or index >= n_positions:
            return JointSample(sec, nanosec, None)
        (position,) = _DOUBLE.unpack_from(buffer, _HEADER + offset + 8 * index)
    except struct.error as exc:
        raise ValueError(f"truncated JointState: {exc}") from None
    return JointSample(sec, nanosec, position)


def header_stamp(buffer: bytes) -> tuple[int, int]:
    """(sec, nanosec) of a serialized stamped message (its header comes
    first), little-endian XCDR1."""
    try:
        sec, nanosec = _STAMP.unpack_from(buffer, _HEADER)[:2]
    except struct.error as exc:
        raise ValueError(f"truncated message: {exc}") from None
    return sec, nanosec


#: The doubles of the messages read raw after their header: TwistStamped's
#: twist (linear x, y, z, angular x, y, z); Imu's orientation (x, y, z, w),
#: its covariance, angular velocity, covariance, linear acceleration,
#: covariance (fixed-size arrays: no length before them).
#: The doubles after the header of the stamped messages read here: a
#: TwistStamped's 6, an Imu's 37, a FluidPressure's or Temperature's 2 (the
#: value and its variance).
TWIST_DOUBLES, IMU_DOUBLES, SCALAR_DOUBLES = 6, 37, 2
_DOUBLES = {n: struct.Struct(f"<{n}d") for n in (TWIST_DOUBLES, IMU_DOUBLES, SCALAR_DOUBLES)}


def stamped_doubles(buffer: bytes, count: int) -> tuple[int, int, tuple] | None:
    """(sec, nanosec, the ``count`` doubles after the header) of a serialized
    stamped message whose body is doubles alone (TwistStamped: 6, Imu: 37,
    FluidPressure and Temperature: 2),
    or None when the buffer is not little-endian XCDR1.

    Raises ValueError when the buffer ends before the fields it announces."""
    return _after_header(buffer, 8, _DOUBLES[count])


def _after_header(buffer: bytes, align: int, body: struct.Struct):
    """(sec, nanosec, ``body`` unpacked at the first ``align``-aligned offset
    after the header), None where the buffer is not little-endian XCDR1;
    ValueError where it ends before its fields."""
    if buffer[:2] != CDR_LE:
        return None
    try:
        sec, nanosec, length = _STAMP.unpack_from(buffer, _HEADER)
        offset = 12 + length
        offset += -offset % align
        return sec, nanosec, body.unpack_from(buffer, _HEADER + offset)
    except struct.error as exc:
        raise ValueError(f"truncated message: {exc}") from None


# --- writing: the per-sample messages --------------------------------------------

_ENCAPSULATION = b"\x00\x01\x00\x00"


def _string(text: bytes, offset: int) -> tuple[bytes, int]:
    """A CDR string at ``offset`` (from the end of the encapsulation): its
    uint32 length, counting the NUL, aligned to 4, then the bytes."""
    pad = -offset % 4
    data = b"\x00" * pad + struct.pack("<I", len(text) + 1) + text + b"\x00"
    return data, offset + len(data)


def _header(sec: int, nanosec: int, frame_id: bytes) -> tuple[bytes, int]:
    stamp = struct.pack("<iI", sec, nanosec)
    frame, offset = _string(frame_id, 8)
    return stamp + frame, offset


def _align(offset: int, size: int) -> bytes:
    return b"\x00" * (-offset % size)


def wrench_packer(frame_id: bytes):
    """geometry_msgs/WrenchStamped in one frame (force x, z; no torque): the
    layout depends on the frame's length alone, so one precompiled struct
    packs a whole message."""
    text = frame_id + b"\x00"
    pad = -(12 + len(text)) % 8
    layout = struct.Struct(f"<4siII{len(text)}s{pad}x6d")

    def pack(sec: int, nanosec: int, x: float, z: float) -> bytes:
        return layout.pack(_ENCAPSULATION, sec, nanosec, len(text), text, x, 0.0, z, 0.0, 0.0,
                           0.0)
    return pack


def joint_state_packer(joint: bytes):
    """sensor_msgs/JointState of one joint's position (an empty frame, no
    velocity or effort), precompiled as the wrench's."""
    name = joint + b"\x00"
    offset = 12 + 1  # stamp, frame length, the empty frame's NUL
    pad_names = -offset % 4
    offset += pad_names + 4 + 4 + len(name)  # count, length, name
    pad_count = -offset % 4
    offset += pad_count + 4
    pad_value = -offset % 8
    layout = struct.Struct(f"<4siIIs{pad_names}xII{len(name)}s{pad_count}xI{pad_value}xdII")

    def pack(sec: int, nanosec: int, position: float) -> bytes:
        return layout.pack(_ENCAPSULATION, sec, nanosec, 1, b"\x00", 1, len(name), name, 1,
                           position, 0, 0)
    return pack


_FLOAT64 = struct.Struct("<4sd")


def float64_cdr(value: float) -> bytes:
    return _FLOAT64.pack(_ENCAPSULATION, value)


def twist_cdr(sec: int, nanosec: int, frame_id: bytes, linear: tuple[float, float, float]
              ) -> bytes:
    """geometry_msgs/TwistStamped: a header, then linear and angular."""
    header, offset = _header(sec, nanosec, frame_id)
    return (_ENCAPSULATION + header + _align(offset, 8)
            + struct.pack("<6d", *linear, 0.0, 0.0, 0.0))


_NOT_GIVEN = (-1.0,) + (0.0,) * 8  # a covariance of -1: the field is not given


def imu_cdr(sec: int, nanosec: int, frame_id: bytes, orientation=None,
            acceleration=None) -> bytes:
    """sensor_msgs/Imu with the orientation (x, y, z, w) or the specific force
    (x, y, z); what is not given is marked so, as mavlink_bridge sends it."""
    header, offset = _header(sec, nanosec, frame_id)
    given = (0.0,) * 9
    q = orientation or (0.0, 0.0, 0.0, 1.0)
    a = acceleration or (0.0, 0.0, 0.0)
    return (_ENCAPSULATION + header + _align(offset, 8) + struct.pack(
        "<4d9d3d9d3d9d", *q, *(given if orientation else _NOT_GIVEN), 0.0, 0.0, 0.0,
        *_NOT_GIVEN, *a, *(given if acceleration else _NOT_GIVEN)))


def scalar_cdr(sec: int, nanosec: int, value: float) -> bytes:
    """sensor_msgs/FluidPressure or Temperature (no frame): value, variance 0."""
    header, offset = _header(sec, nanosec, b"")
    return _ENCAPSULATION + header + _align(offset, 8) + struct.pack("<2d", value, 0.0)


_BATTERY_HEAD = struct.Struct("<7f4B")  # voltage ... percentage; status, health, tech., present
_BATTERY_VALUES = struct.Struct("<3f")  # voltage, temperature, current


def battery_cdr(sec: int, nanosec: int, frame_id: bytes, voltage: float, current: float
                ) -> bytes:
    """sensor_msgs/BatteryState with its voltage [V] and current [A] (REP 147's
    sign: negative while discharging, as sensor_msgs says); the rest unknown
    (NaN), no cells, present."""
    header, offset = _header(sec, nanosec, frame_id)
    nan = math.nan
    body = _align(offset, 4) + _BATTERY_HEAD.pack(voltage, nan, current, nan, nan, nan, nan,
                                                  0, 0, 0, 1)
    offset += len(body)
    # two empty float32 sequences, then two empty strings (each a length 1: the NUL)
    tail = _align(offset, 4) + struct.pack("<II", 0, 0)
    offset += len(tail)
    location, offset = _string(b"", offset)
    serial, offset = _string(b"", offset)
    return _ENCAPSULATION + header + body + tail + location + serial


def battery_values(buffer: bytes) -> tuple[float, float] | None:
    """(voltage [V], current [A]) of a serialized sensor_msgs/BatteryState, or
    None when the buffer is not little-endian XCDR1. ValueError when it ends
    before its fields."""
    read = _after_header(buffer, 4, _BATTERY_VALUES)
    if read is None:
        return None
    voltage, _, current = read[2]
    return voltage, current
