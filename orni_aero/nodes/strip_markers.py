# Copyright 2026 orni_aero developers
# SPDX-License-Identifier: Apache-2.0
"""aero_node's ``aero/strips``: the wing's strips in RViz, coloured by their
flow state, with a line along each strip's force. The geometry is
:class:`~orni_aero.onboard.markers.StripGeometry`'s (no ROS); this module
fills the messages."""

from __future__ import annotations

from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from orni_aero.onboard.estimator import Estimate
from orni_aero.onboard.markers import TRIANGLE_CORNERS, StripGeometry

#: Length of a force arrow per newton of strip force [m/N].
ARROW_SCALE = 2.0
GREEN = ColorRGBA(r=0.1, g=0.8, b=0.2, a=0.9)
RED = ColorRGBA(r=0.9, g=0.1, b=0.1, a=0.9)
BLUE = ColorRGBA(r=0.2, g=0.4, b=1.0, a=0.9)
#: The colours of one strip's six vertices (two triangles).
GREEN_QUAD, RED_QUAD = (GREEN,) * 6, (RED,) * 6


class StripMarkers:
    """The strip markers for one wing, built once per configuration and
    filled in at each publish: a TRIANGLE_LIST with a flat quad per strip of
    both wings, coloured per vertex (green attached, red separated), and a
    LINE_LIST with a line per strip along its force (thrust x, lift z),
    ARROW_SCALE m per N, in ``frame_id``.

    Two list markers rather than a marker per strip: rclpy converts a Marker
    to C field by field, nested fields included, and 4 x n_strips of them
    cost about twice what these do."""

    def __init__(self, wing, frame_id: str):
        self._geometry = geometry = StripGeometry(wing)
        self._corners = [Point(x=x) for x in geometry.corner_x.tolist()]
        strips = Marker(type=Marker.TRIANGLE_LIST, action=Marker.ADD, ns="strips", id=0,
                        color=GREEN, points=[self._corners[4 * quad + corner]
                                             for quad in range(2 * geometry.n_strips)
                                             for corner in TRIANGLE_CORNERS])
        strips.scale.x = strips.scale.y = strips.scale.z = 1.0
        forces = Marker(type=Marker.LINE_LIST, action=Marker.ADD, ns="forces", id=0,
                        color=BLUE, points=[Point() for _ in range(4 * geometry.n_strips)])
        forces.scale.x = 0.002  # line width [m]
        for marker in (strips, forces):
            marker.header.frame_id = frame_id
        self._strip_marker, self._force_marker = strips, forces
        self._marker_array = MarkerArray(markers=[strips, forces])

    def at(self, est: Estimate, stamp) -> MarkerArray:
        """The strips at the estimate's flap angle and flow state."""
        strips = est.instant.strips
        beta = est.flap.flap_angle
        ys, zs = self._geometry.corners(beta)
        for corner, y, z in zip(self._corners, ys.tolist(), zs.tolist(), strict=True):
            corner.y, corner.z = y, z
        per_strip = [GREEN_QUAD if attached else RED_QUAD
                     for attached in strips.attached.tolist()]
        self._strip_marker.colors = [c for quad in per_strip for c in quad] * 2
        start_y, start_z, end_x, end_z = self._geometry.force_lines(
            beta, strips.thrust, est.lift_scale * strips.lift, est.angle_of_attack, ARROW_SCALE)
        points = self._force_marker.points
        for start, end, x, y, z0, x1, z1 in zip(
                points[0::2], points[1::2], self._geometry.line_x.tolist(), start_y.tolist(),
                start_z.tolist(), end_x.tolist(), end_z.tolist(), strict=True):
            start.x, start.y, start.z = x, y, z0
            end.x, end.y, end.z = x1, y, z1
        self._strip_marker.header.stamp = self._force_marker.header.stamp = stamp
        return self._marker_array
