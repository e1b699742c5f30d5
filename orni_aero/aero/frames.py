# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""Frames and angles of the aircraft in flight (REP 103): body axes x
forward, z up; wind axes x along the flight path (thrust), z normal to it
(lift, Eqs. 37-38). The model's theta_a is the pitch of the flapping axis
relative to the free stream: attitude pitch minus the flight-path angle,
``sin(gamma) = climb rate / true airspeed`` (still air)."""

from __future__ import annotations

import math

import numpy as np


def flight_path_angle(climb_rate: float, airspeed: float) -> float:
    """gamma [rad] from the climb rate [m/s, up positive] and the true
    airspeed [m/s] (still air: the air-relative velocity is the flight path)."""
    return math.asin(max(-1.0, min(1.0, climb_rate / airspeed)))


def body_force(thrust: float, lift: float, angle: float) -> tuple[float, float]:
    """Wind-axis thrust and lift as body-axis (x, z) at angle of attack
    ``angle`` [rad]: Fx = T cos a + L sin a, Fz = L cos a - T sin a."""
    cos_a, sin_a = math.cos(angle), math.sin(angle)
    return thrust * cos_a + lift * sin_a, lift * cos_a - thrust * sin_a


def wind_force(force_x: float, force_z: float, angle: float) -> tuple[float, float]:
    """Body-axis (x, z) as wind-axis (thrust, lift): the inverse of
    :func:`body_force`."""
    cos_a, sin_a = math.cos(angle), math.sin(angle)
    return force_x * cos_a - force_z * sin_a, force_z * cos_a + force_x * sin_a


def body_drag_force(dynamic_pressure: float, drag_area: float,
                    angle: float) -> tuple[float, float]:
    """The body's drag q*CdA along the air flow (against the flight path),
    in body axes."""
    return body_force(-dynamic_pressure * drag_area, 0.0, angle)


def quaternion_rep103(roll: float, pitch: float, yaw: float) -> tuple[float, ...]:
    """MAVLink attitude (FRD body in NED: pitch nose up, yaw clockwise from
    north) as an REP 103 orientation (FLU body in ENU): roll stays, pitch
    changes sign, yaw = pi/2 - yaw. Returns (x, y, z, w), ZYX order."""
    r, p, y = roll, -pitch, math.pi / 2 - yaw
    cr, sr = math.cos(r / 2), math.sin(r / 2)
    cp, sp = math.cos(p / 2), math.sin(p / 2)
    cy, sy = math.cos(y / 2), math.sin(y / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


def pitch_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Body pitch, nose up positive, from an orientation in REP 103 (FLU body,
    ENU world): a positive rotation about +y (left) puts the nose down, so the
    pitch is minus that rotation."""
    sin_rotation_y = max(-1.0, min(1.0, 2.0 * (w * y - z * x)))
    return -math.asin(sin_rotation_y)


def euler_of_quaternion(w, x, y, z):
    """(roll, pitch, yaw) [rad] of unit quaternions (ZYX, aerospace)."""
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw
