"""base_node: /cmd_vel -> wheel speeds with saturation and a command watchdog; wheel odometry.

Commands are turned into wheel speeds when they arrive; a ROS-time timer publishes /wheel_cmd at
a fixed rate, so the motors get a steady stream (zeros while the watchdog holds the robot) and
the same node runs on wall time and on the simulator's /clock. Wheel feedback on /wheel_states is
integrated into /odom and the tf odom -> base_link.
"""
import threading

import diagnostic_updater
import numpy as np
import rospy
import tf2_ros
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import TransformStamped, Twist
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from mecanum_base.kinematics import (WHEEL_NAMES, inverse_kinematics, is_finite_twist,
                                     limit_acceleration, saturate)
from mecanum_base.odometry import WheelOdometry
from mecanum_base.settings import BaseNodeSettings
from mecanum_common.conversions import yaw_to_quaternion
from mecanum_common.ros.node import make_updater, read_settings

WATCHDOG_WAITING = 'waiting for first /cmd_vel'
WATCHDOG_ACTIVE = 'commands arriving'
WATCHDOG_TIMEOUT = 'timed out, robot stopped'
WATCHDOG_REJECTED = 'last command rejected (non-finite), robot stopped'
WATCHDOG_LEVELS = {WATCHDOG_ACTIVE: DiagnosticStatus.OK, WATCHDOG_WAITING: DiagnosticStatus.OK,
                   WATCHDOG_REJECTED: DiagnosticStatus.WARN, WATCHDOG_TIMEOUT: DiagnosticStatus.ERROR}
WATCHDOG_TASK = 'command watchdog and odometry'
DIAGNOSTICS_CHECK_S = 0.1
"""How often the publication loop asks the diagnostic updater whether its period is due [s]."""
# /wheel_cmd may run this much off rate_hz before its diagnostic warns (timer jitter under load).
RATE_TOLERANCE = 0.1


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

    def __init__(self, settings: BaseNodeSettings):
        self.geometry = settings.geometry()
        self.period_s = 1.0 / settings.rate_hz
        self.cmd_vel_timeout_s = settings.cmd_vel_timeout
        self.odom_frame = settings.odom_frame
        self.base_frame = settings.base_frame
        self.publish_tf = settings.publish_tf
        self.max_feedback_gap_s = settings.max_feedback_gap_s
        self.odometry = WheelOdometry(self.geometry, settings.noise())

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

        self.wheel_cmd_pub = rospy.Publisher('wheel_cmd', JointState, queue_size=10)
        self.odom_pub = rospy.Publisher('odom', Odometry, queue_size=10)
        self.tf_broadcaster = tf2_ros.TransformBroadcaster() if self.publish_tf else None
        self.updater = make_updater('mecanum_base')
        self.updater.add(WATCHDOG_TASK, self.diagnose_watchdog)
        self.wheel_cmd_diagnostic = diagnostic_updater.HeaderlessTopicDiagnostic(
            '/wheel_cmd', self.updater, diagnostic_updater.FrequencyStatusParam(
                {'min': settings.rate_hz, 'max': settings.rate_hz}, RATE_TOLERANCE, 10))
        rospy.Subscriber('cmd_vel', Twist, self.on_cmd_vel, queue_size=10)
        rospy.Subscriber('wheel_states', JointState, self.on_wheel_states, queue_size=20)
        self._diagnostics_due = None
        self._timer = rospy.Timer(rospy.Duration(self.period_s), self.on_tick)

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
        self.wheel_cmd_diagnostic.tick()
        # The publication loop drives the updater, which publishes every ~diagnostic_period;
        # asking it every DIAGNOSTICS_CHECK_S instead of every tick keeps that period to within
        # DIAGNOSTICS_CHECK_S at a tenth of the cost (its own check builds ROS time objects).
        t = now.to_sec()
        if self._diagnostics_due is None or t >= self._diagnostics_due or \
                t < self._diagnostics_due - DIAGNOSTICS_CHECK_S:   # time jumped back
            self._diagnostics_due = t + DIAGNOSTICS_CHECK_S
            self.updater.update()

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
        if self.tf_broadcaster is not None and \
                self.tf_broadcaster.pub_tf.get_num_connections() > 0:   # no listener: no work
            tf = TransformStamped()
            tf.header = msg.header
            tf.child_frame_id = self.base_frame
            tf.transform.translation.x = odo.x
            tf.transform.translation.y = odo.y
            tf.transform.rotation.z = qz
            tf.transform.rotation.w = qw
            self.tf_broadcaster.sendTransform(tf)

    # ---- diagnostics ----------------------------------------------------------------------
    def diagnose_watchdog(self, stat: diagnostic_updater.DiagnosticStatusWrapper):
        with self._lock:
            state = self._watchdog_state
        stat.summary(WATCHDOG_LEVELS[state], state)
        stat.add('watchdog_state', state)
        stat.add('cmd_vel_timeout_s', '%g' % self.cmd_vel_timeout_s)
        stat.add('watchdog_trips', str(self.watchdog_trips))
        stat.add('saturation_events', str(self.saturation_events))
        stat.add('last_saturation_factor', '%.3f' % self.last_saturation_factor)
        stat.add('acceleration_limited_ticks', str(self.accel_limited_ticks))
        stat.add('rejected_cmd_vel', str(self.rejected_twists))
        stat.add('rejected_wheel_states', str(self.rejected_wheel_states))
        stat.add('odom_x_m', '%.3f' % self.odometry.x)
        stat.add('odom_y_m', '%.3f' % self.odometry.y)
        stat.add('odom_yaw_rad', '%.3f' % self.odometry.theta)
        return stat


def main():
    rospy.init_node('base_node')
    settings = read_settings(BaseNodeSettings)
    BaseNode(settings)
    rospy.loginfo('base_node: r = %.3f m, lx = %.3f m, ly = %.3f m, max wheel speed %.1f rad/s, '
                  '/wheel_cmd at %.0f Hz, cmd_vel timeout %.2f s.', settings.wheel_radius_m,
                  settings.half_wheelbase_m, settings.half_track_m,
                  settings.max_wheel_speed_rad_s, settings.rate_hz, settings.cmd_vel_timeout)
    rospy.spin()
