"""base_node: /cmd_vel -> wheel speeds with saturation and a command watchdog; wheel odometry.

Commands are turned into wheel speeds when they arrive; a ROS-time timer publishes /wheel_cmd at
a fixed rate, so the motors get a steady stream (zeros while the watchdog holds the robot) and
the same node runs on wall time and on the simulator's /clock. Wheel feedback on /wheel_states is
integrated into /odom and the tf odom -> base_link.
"""
import math
import threading

import numpy as np
import rospy
import tf2_ros
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TransformStamped, Twist
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from mecanum_base.ros import ros_params
from mecanum_base.kinematics import (WHEEL_NAMES, MecanumGeometry, inverse_kinematics,
                                     is_finite_twist, limit_acceleration, saturate)
from mecanum_base.odometry import OdometryNoise, WheelOdometry

WATCHDOG_WAITING = 'waiting for first /cmd_vel'
WATCHDOG_ACTIVE = 'commands arriving'
WATCHDOG_TIMEOUT = 'timed out, robot stopped'
WATCHDOG_REJECTED = 'last command rejected (non-finite), robot stopped'


def yaw_to_quaternion(yaw):
    """(x, y, z, w) of a rotation about z."""
    return 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)


def wheel_vector(msg: JointState, field: str):
    """The FL, FR, RL, RR values of ``field`` from a JointState matched by joint name.

    Returns None when a wheel is missing, the field's length does not match the names, or a value
    is not finite.
    """
    values = getattr(msg, field)
    if len(values) != len(msg.name):
        return None
    index = {name: i for i, name in enumerate(msg.name)}
    try:
        out = np.array([values[index[name]] for name in WHEEL_NAMES], dtype=float)
    except KeyError:
        return None
    return out if np.all(np.isfinite(out)) else None


class BaseNode:
    """Owns the publishers; configured with plain values by main()."""

    def __init__(self, geometry: MecanumGeometry, noise: OdometryNoise, rate_hz: float,
                 cmd_vel_timeout_s: float, odom_frame: str, base_frame: str, publish_tf: bool,
                 max_feedback_gap_s: float):
        self.geometry = geometry
        self.period_s = 1.0 / rate_hz
        self.cmd_vel_timeout_s = cmd_vel_timeout_s
        self.odom_frame = odom_frame
        self.base_frame = base_frame
        self.publish_tf = publish_tf
        self.max_feedback_gap_s = max_feedback_gap_s
        self.odometry = WheelOdometry(geometry, noise)

        self._lock = threading.Lock()
        self._target = np.zeros(4)
        self._last_cmd_time = None
        self._last_published = np.zeros(4)
        self._watchdog_state = WATCHDOG_WAITING
        self.saturation_events = 0
        self.last_saturation_factor = 1.0
        self.rejected_twists = 0
        self.rejected_wheel_states = 0
        self.watchdog_trips = 0
        self.accel_limited_ticks = 0
        self._last_feedback_stamp = None

        self.wheel_cmd_pub = rospy.Publisher('/wheel_cmd', JointState, queue_size=10)
        self.odom_pub = rospy.Publisher('/odom', Odometry, queue_size=10)
        self.diag_pub = rospy.Publisher('/diagnostics', DiagnosticArray, queue_size=5)
        self.tf_broadcaster = tf2_ros.TransformBroadcaster() if publish_tf else None
        rospy.Subscriber('/cmd_vel', Twist, self.on_cmd_vel, queue_size=10)
        rospy.Subscriber('/wheel_states', JointState, self.on_wheel_states, queue_size=20)
        self._timer = rospy.Timer(rospy.Duration(self.period_s), self.on_tick)
        self._diag_timer = rospy.Timer(rospy.Duration(1.0), self.on_diagnostics)

    # ---- commands -------------------------------------------------------------------------
    def on_cmd_vel(self, msg: Twist):
        vx, vy, wz = msg.linear.x, msg.linear.y, msg.angular.z
        now = rospy.Time.now()
        if not is_finite_twist(vx, vy, wz):
            with self._lock:
                self._target = np.zeros(4)
                self._last_cmd_time = now
                self._watchdog_state = WATCHDOG_REJECTED
                self.rejected_twists += 1
            rospy.logwarn_throttle(
                1.0, 'Rejected /cmd_vel with non-finite value (%r, %r, %r); stopping the wheels '
                '(%d rejected so far).' % (vx, vy, wz, self.rejected_twists))
            return
        wheels, factor = saturate(inverse_kinematics(self.geometry, vx, vy, wz),
                                  self.geometry.max_wheel_speed_rad_s)
        with self._lock:
            self._target = wheels
            self._last_cmd_time = now
            self._watchdog_state = WATCHDOG_ACTIVE
            self.last_saturation_factor = factor
            if factor < 1.0:
                self.saturation_events += 1
        if factor < 1.0:
            rospy.logwarn_throttle(
                2.0, '/cmd_vel (%.3f m/s, %.3f m/s, %.3f rad/s) needs wheel speeds above %.2f '
                'rad/s: all wheels scaled by %.3f to keep the direction.'
                % (vx, vy, wz, self.geometry.max_wheel_speed_rad_s, factor))

    def on_tick(self, event):
        now = rospy.Time.now()
        with self._lock:
            target = self._target
            last = self._last_cmd_time
            if last is not None and now < last:
                # Time jumped back (simulation restarted): treat the command as stale.
                last = None
                self._last_cmd_time = None
            if last is not None and (now - last).to_sec() > self.cmd_vel_timeout_s:
                if self._watchdog_state != WATCHDOG_TIMEOUT:
                    self.watchdog_trips += 1
                self._watchdog_state = WATCHDOG_TIMEOUT
            state = self._watchdog_state
        if state == WATCHDOG_TIMEOUT:
            rospy.logerr_throttle(
                5.0, "Haven't received /cmd_vel for %g s. Stopping robot until it continues."
                % self.cmd_vel_timeout_s)
        if state != WATCHDOG_ACTIVE:
            target = np.zeros(4)
        wheels, limited = limit_acceleration(self._last_published, target,
                                             self.geometry.max_wheel_accel_rad_s2, self.period_s)
        if limited:
            self.accel_limited_ticks += 1
        self._last_published = wheels
        msg = JointState()
        msg.header.stamp = now
        msg.name = list(WHEEL_NAMES)
        msg.velocity = [float(w) for w in wheels]
        self.wheel_cmd_pub.publish(msg)

    # ---- odometry -------------------------------------------------------------------------
    def on_wheel_states(self, msg: JointState):
        speeds = wheel_vector(msg, 'velocity')
        if speeds is None:
            self.rejected_wheel_states += 1
            rospy.logwarn_throttle(
                2.0, 'Rejected /wheel_states: needs finite velocities for joints %s '
                '(%d rejected so far).' % (', '.join(WHEEL_NAMES), self.rejected_wheel_states))
            return
        angles = wheel_vector(msg, 'position') if msg.position else None
        stamp = msg.header.stamp if not msg.header.stamp.is_zero() else rospy.Time.now()
        last, self._last_feedback_stamp = self._last_feedback_stamp, stamp
        dt = 0.0 if last is None else (stamp - last).to_sec()
        if dt < 0.0 or dt > self.max_feedback_gap_s:
            if last is not None:
                rospy.logwarn_throttle(
                    2.0, '/wheel_states gap of %.3f s (limit %.3f s): odometry not advanced '
                    'over it.' % (dt, self.max_feedback_gap_s))
            dt = 0.0
        self.odometry.update(speeds, dt, angles)
        self.publish_odometry(stamp)

    def publish_odometry(self, stamp):
        odo = self.odometry
        qx, qy, qz, qw = yaw_to_quaternion(odo.theta)
        msg = Odometry()
        msg.header.stamp = stamp
        msg.header.frame_id = self.odom_frame
        msg.child_frame_id = self.base_frame
        msg.pose.pose.position.x = odo.x
        msg.pose.pose.position.y = odo.y
        msg.pose.pose.orientation.z = qz
        msg.pose.pose.orientation.w = qw
        msg.pose.covariance = odo.pose_covariance()
        msg.twist.twist.linear.x = float(odo.twist[0])
        msg.twist.twist.linear.y = float(odo.twist[1])
        msg.twist.twist.angular.z = float(odo.twist[2])
        msg.twist.covariance = odo.twist_covariance()
        self.odom_pub.publish(msg)
        if self.tf_broadcaster is not None:
            tf = TransformStamped()
            tf.header = msg.header
            tf.child_frame_id = self.base_frame
            tf.transform.translation.x = odo.x
            tf.transform.translation.y = odo.y
            tf.transform.rotation.z = qz
            tf.transform.rotation.w = qw
            self.tf_broadcaster.sendTransform(tf)

    # ---- diagnostics ----------------------------------------------------------------------
    def on_diagnostics(self, event):
        with self._lock:
            state = self._watchdog_state
        status = DiagnosticStatus()
        status.name = '%s: command watchdog and odometry' % rospy.get_name().lstrip('/')
        status.hardware_id = 'mecanum_base'
        if state == WATCHDOG_ACTIVE:
            status.level, status.message = DiagnosticStatus.OK, state
        elif state == WATCHDOG_WAITING:
            status.level, status.message = DiagnosticStatus.OK, state
        elif state == WATCHDOG_REJECTED:
            status.level, status.message = DiagnosticStatus.WARN, state
        else:
            status.level, status.message = DiagnosticStatus.ERROR, state
        values = [('watchdog_state', state),
                  ('cmd_vel_timeout_s', '%g' % self.cmd_vel_timeout_s),
                  ('watchdog_trips', str(self.watchdog_trips)),
                  ('saturation_events', str(self.saturation_events)),
                  ('last_saturation_factor', '%.3f' % self.last_saturation_factor),
                  ('acceleration_limited_ticks', str(self.accel_limited_ticks)),
                  ('rejected_cmd_vel', str(self.rejected_twists)),
                  ('rejected_wheel_states', str(self.rejected_wheel_states)),
                  ('odom_x_m', '%.3f' % self.odometry.x), ('odom_y_m', '%.3f' % self.odometry.y),
                  ('odom_yaw_rad', '%.3f' % self.odometry.theta)]
        status.values = [KeyValue(key=k, value=v) for k, v in values]
        array = DiagnosticArray()
        array.header.stamp = rospy.Time.now()
        array.status = [status]
        self.diag_pub.publish(array)


def read_noise() -> OdometryNoise:
    d = OdometryNoise()
    return OdometryNoise(**{name: ros_params.get_float(name, getattr(d, name), 0.0)
                            for name in d.__dataclass_fields__})


def main():
    rospy.init_node('base_node')
    try:
        geometry = ros_params.get_geometry()
        noise = read_noise()
        rate_hz = ros_params.get_float('rate_hz', 50.0, 1.0, 1000.0)
        timeout = ros_params.get_float('cmd_vel_timeout', 0.25, 0.0, 10.0, low_inclusive=False)
        odom_frame = ros_params.get_str('odom_frame', 'odom')
        base_frame = ros_params.get_str('base_frame', 'base_link')
        publish_tf = ros_params.get_bool('publish_tf', True)
        max_gap = ros_params.get_float('max_feedback_gap_s', 0.5, 0.0, 10.0, low_inclusive=False)
    except ros_params.ParameterError as exc:
        ros_params.fail(exc)
    BaseNode(geometry, noise, rate_hz, timeout, odom_frame, base_frame, publish_tf, max_gap)
    rospy.loginfo('base_node: r = %.3f m, lx = %.3f m, ly = %.3f m, max wheel speed %.1f rad/s, '
                  '/wheel_cmd at %.0f Hz, cmd_vel timeout %.2f s.', geometry.wheel_radius_m,
                  geometry.half_wheelbase_m, geometry.half_track_m,
                  geometry.max_wheel_speed_rad_s, rate_hz, timeout)
    rospy.spin()
