"""aero_node: live lift, thrust, power and stall state from flap angle and
airspeed. A thin adapter over :class:`orni_aero.estimator.AeroEstimator`.

Inputs (sensor-data QoS): ``flap_state`` (sensor_msgs/JointState, joint
``inputs.flap_joint``), ``airspeed`` (geometry_msgs/TwistStamped,
twist.linear.x), optional ``imu`` (sensor_msgs/Imu, orientation gives body
pitch), ``air_pressure`` and ``air_temperature``. Outputs (reliable): see the
README's topic table. Every flap sample that gives an estimate publishes the
instantaneous wrench, power and stall share at the sample's time stamp; the
cycle means and the strip markers follow at ``diagnostics.mean_rate_hz`` while
estimates are being made; ``/diagnostics`` at ``diagnostics.rate_hz``.
"""

from __future__ import annotations

import gc
import math
import sys
import threading

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, TwistStamped, WrenchStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import FluidPressure, Imu, JointState, Temperature
from std_msgs.msg import ColorRGBA, Float64
from visualization_msgs.msg import Marker, MarkerArray

from orni_aero.config import Config
from orni_aero.estimator import ERROR, WARN, AeroEstimator, Estimate
from orni_aero.nodes.input_thread import InputThread
from orni_aero.nodes.lifecycle import run_node
from orni_aero.nodes.parameters import declare_config, watch_config

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: Length of a force arrow per newton of strip force [m/N].
ARROW_SCALE = 2.0
GREEN = ColorRGBA(r=0.1, g=0.8, b=0.2, a=0.9)
RED = ColorRGBA(r=0.9, g=0.1, b=0.1, a=0.9)


def stamp_seconds(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def pitch_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Body pitch, nose up positive, from an orientation in REP 103 (FLU body,
    ENU world): a positive rotation about +y (left) puts the nose down, so the
    pitch is minus that rotation."""
    sin_rotation_y = max(-1.0, min(1.0, 2.0 * (w * y - z * x)))
    return -math.asin(sin_rotation_y)


class AeroNode(Node):
    def __init__(self):
        super().__init__("aero_node")
        self.cfg = declare_config(self)
        self.estimator = AeroEstimator(self.cfg)
        # The inputs may arrive on a thread of their own; the estimator is shared.
        self._lock = threading.Lock()
        watch_config(self, lambda: self.cfg, self._reconfigure)
        self.missing_joint = 0
        self._last_stamp = self.get_clock().now().to_msg()

        sensor = qos_profile_sensor_data
        inputs = [(JointState, "flap_state", self.on_flap),
                  (TwistStamped, "airspeed", self.on_airspeed),
                  (Imu, "imu", self.on_imu),
                  (FluidPressure, "air_pressure", self.on_pressure),
                  (Temperature, "air_temperature", self.on_temperature)]
        self.input_thread = None
        if self.cfg.inputs.input_thread:
            self.input_thread = InputThread(self, inputs, sensor)
        else:
            for msg_type, topic, callback in inputs:
                self.create_subscription(msg_type, topic, callback, sensor)

        self.pub_wrench = self.create_publisher(WrenchStamped, "aero/wrench", RELIABLE)
        self.pub_wrench_mean = self.create_publisher(WrenchStamped, "aero/wrench_mean",
                                                     RELIABLE)
        self.pub_power = self.create_publisher(Float64, "aero/power", RELIABLE)
        self.pub_power_mean = self.create_publisher(Float64, "aero/power_mean", RELIABLE)
        self.pub_efficiency = self.create_publisher(Float64, "aero/efficiency", RELIABLE)
        self.pub_lift_to_weight = self.create_publisher(Float64, "aero/lift_to_weight",
                                                        RELIABLE)
        self.pub_stall = self.create_publisher(Float64, "aero/stall_fraction", RELIABLE)
        self.pub_strips = self.create_publisher(MarkerArray, "aero/strips", RELIABLE)
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics",
                                                     RELIABLE)
        self._instant_wrench = WrenchStamped()
        self._instant_wrench.header.frame_id = self.cfg.inputs.frame_id
        self._instant_power, self._instant_stall = Float64(), Float64()
        self._build_markers()
        self._timers = []
        self._start_timers()
        self.get_logger().info(
            f"estimating for a {self.cfg.wing.span_m:g} m {self.cfg.wing.planform} wing, "
            f"{self.cfg.model.variant} variant; flap joint '{self.cfg.inputs.flap_joint}'")

    # -- configuration -------------------------------------------------------

    def _start_timers(self) -> None:
        for timer in self._timers:
            self.destroy_timer(timer)
        d = self.cfg.diagnostics
        self._timers = [self.create_timer(1.0 / d.rate_hz, self.publish_diagnostics),
                        self.create_timer(1.0 / d.mean_rate_hz, self.publish_means)]

    def _reconfigure(self, cfg: Config) -> None:
        rates_changed = (cfg.diagnostics.rate_hz != self.cfg.diagnostics.rate_hz
                         or cfg.diagnostics.mean_rate_hz != self.cfg.diagnostics.mean_rate_hz)
        self.cfg = cfg
        with self._lock:
            self.estimator.configure(cfg)
            self._instant_wrench.header.frame_id = cfg.inputs.frame_id
        self._build_markers()
        if rates_changed:
            self._start_timers()
        self.get_logger().info("parameters changed: configuration applied")

    # -- inputs ----------------------------------------------------------------

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _time_of(self, header) -> float:
        """The message's stamp; the receive time where the stamp is unset."""
        t = stamp_seconds(header.stamp)
        return t if t > 0.0 else self._now()

    def on_flap(self, msg: JointState) -> None:
        try:
            index = msg.name.index(self.cfg.inputs.flap_joint)
            angle = float(msg.position[index])
        except (ValueError, IndexError):
            self.missing_joint += 1
            return
        with self._lock:
            result = self.estimator.flap_sample(self._time_of(msg.header), angle)
        if isinstance(result, Estimate):
            self._publish_instant(result, msg.header.stamp)

    def on_airspeed(self, msg: TwistStamped) -> None:
        with self._lock:
            self.estimator.airspeed_sample(self._time_of(msg.header),
                                           float(msg.twist.linear.x))

    def on_imu(self, msg: Imu) -> None:
        q = msg.orientation
        if msg.orientation_covariance[0] == -1.0:  # "no orientation" (sensor_msgs/Imu)
            return
        with self._lock:
            self.estimator.pitch_sample(self._time_of(msg.header),
                                        pitch_from_quaternion(q.x, q.y, q.z, q.w))

    def on_pressure(self, msg: FluidPressure) -> None:
        with self._lock:
            self.estimator.air_data_sample(self._time_of(msg.header),
                                           pressure_pa=float(msg.fluid_pressure))

    def on_temperature(self, msg: Temperature) -> None:
        with self._lock:
            self.estimator.air_data_sample(self._time_of(msg.header),
                                           temperature_c=float(msg.temperature))

    # -- outputs --------------------------------------------------------------------

    def _wrench(self, stamp, thrust: float, lift: float) -> WrenchStamped:
        msg = WrenchStamped()
        msg.header.stamp = stamp
        msg.header.frame_id = self.cfg.inputs.frame_id
        msg.wrench.force.x = thrust
        msg.wrench.force.z = lift
        return msg

    def _publish_instant(self, est: Estimate, stamp) -> None:
        # The per-sample messages are built once and filled in: rclpy
        # serializes on publish, so reusing them is safe, and cheaper at 500 Hz.
        wrench = self._instant_wrench
        wrench.header.stamp = stamp
        wrench.wrench.force.x = est.instant.thrust
        wrench.wrench.force.z = est.instant.lift
        self.pub_wrench.publish(wrench)
        self._instant_power.data = est.instant.power_mech
        self.pub_power.publish(self._instant_power)
        self._instant_stall.data = est.instant.stall_fraction
        self.pub_stall.publish(self._instant_stall)
        self._last_stamp = stamp

    def _estimating(self) -> bool:
        """Estimates are being made: the latest flap sample gave one, and its
        stamp is not older than the flap error timeout by the node's clock."""
        return (self.estimator.last_estimate is not None
                and self.estimator.last_refusal is None
                and self._now() - self.estimator.flap.time
                <= self.cfg.inputs.flap_error_timeout_s)

    def publish_means(self) -> None:
        if not self._estimating():
            return
        est = self.estimator.last_estimate
        cycle = est.cycle
        self.pub_wrench_mean.publish(self._wrench(self._last_stamp, cycle.thrust, cycle.lift))
        self.pub_power_mean.publish(Float64(data=cycle.power_mech))
        if math.isfinite(cycle.efficiency):
            self.pub_efficiency.publish(Float64(data=cycle.efficiency))
        self.pub_lift_to_weight.publish(Float64(data=cycle.lift_to_weight))
        self.pub_strips.publish(self._markers(est))

    def _build_markers(self) -> None:
        """The marker array for this wing, built once per configuration:
        a box per strip (green attached, red separated) and an arrow of its
        force (thrust x, lift z), on both wings."""
        wing, frame = self.estimator.wing, self.cfg.inputs.frame_id
        array = MarkerArray()
        for side in (0, 1):
            for i, chord in enumerate(wing.chord):
                strip = Marker(type=Marker.CUBE, action=Marker.ADD, ns="strips",
                               id=side * wing.n_strips + i)
                strip.header.frame_id = frame
                strip.scale.x, strip.scale.y, strip.scale.z = float(chord), wing.width, 0.002
                arrow = Marker(type=Marker.ARROW, action=Marker.ADD, ns="forces",
                               id=side * wing.n_strips + i)
                arrow.header.frame_id = frame
                arrow.points = [Point(), Point()]
                arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.002, 0.004, 0.004
                arrow.color = ColorRGBA(r=0.2, g=0.4, b=1.0, a=0.9)
                array.markers += [strip, arrow]
        self._marker_array = array

    def _markers(self, est: Estimate) -> MarkerArray:
        """The strips at the current flap angle and flow state."""
        wing, strips = self.estimator.wing, est.instant.strips
        beta = est.flap.flap_angle
        cos_b, sin_b = math.cos(beta), math.sin(beta)
        markers = iter(self._marker_array.markers)
        for sign in (1.0, -1.0):
            half = 0.5 * sign * beta  # roll about x by the flap angle, left wing up +beta
            roll_x, roll_w = math.sin(half), math.cos(half)
            for i, y in enumerate(wing.y):
                strip, arrow = next(markers), next(markers)
                x, yy, z = -0.5 * float(wing.chord[i]), sign * float(y) * cos_b, float(y) * sin_b
                strip.header.stamp = arrow.header.stamp = self._last_stamp
                position = strip.pose.position
                position.x, position.y, position.z = x, yy, z
                strip.pose.orientation.x, strip.pose.orientation.w = roll_x, roll_w
                strip.color = GREEN if strips.attached[i] else RED
                start, tip = arrow.points
                start.x, start.y, start.z = x, yy, z
                tip.x = x + ARROW_SCALE * float(strips.thrust[i])
                tip.y = yy
                tip.z = z + ARROW_SCALE * float(strips.lift[i])
        return self._marker_array

    def close(self) -> None:
        if self.input_thread is not None:
            self.input_thread.stop()

    def publish_diagnostics(self) -> None:
        now = self._now()
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        with self._lock:
            statuses = self.estimator.diagnostics(now)
        refusal = self.estimator.last_refusal
        for name, level, message, values in statuses:
            if name == "orni_aero: inputs":
                if self.missing_joint:
                    values["samples without the flap joint"] = str(self.missing_joint)
                if refusal is not None and level < ERROR:
                    level = max(level, WARN)
                    message = "no estimates: " + "; ".join(refusal.reasons)
                elif not self._estimating() and refusal is None:
                    level = ERROR
                    message = "no estimates: no recent flap sample"
            status = DiagnosticStatus(level=bytes([level]), name=name, message=message,
                                      hardware_id=self.get_fully_qualified_name())
            status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
            array.status.append(status)
        self.pub_diagnostics.publish(array)


def _spin(node: AeroNode) -> None:
    # Everything built so far lives as long as the node: keep the garbage
    # collector's frequent passes (hundreds of allocations a sample) off it.
    gc.freeze()
    rclpy.spin(node)


def main(args=None) -> int:
    return run_node("aero_node", AeroNode, _spin, args)


if __name__ == "__main__":
    sys.exit(main())
