"""The flap angle read straight from a serialized sensor_msgs/JointState.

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
