"""sim_base: the simulated robot base; also the owner of /clock when the simulation sets the time.

With ``~publish_clock`` true the node steps its physics on wall time multiplied by ``~speed`` and
publishes every step's simulated time on /clock; every other node (with /use_sim_time true) then
runs on that clock. This node never waits on ROS time itself (it is the clock), so its loop is
paced with time.monotonic() and its messages are stamped with its own simulated time. With
``~publish_clock`` false it follows ROS time (wall time, or a clock owned by someone else).

Like the motor board it stands for, it stops the wheels when /wheel_cmd goes silent for
``~wheel_cmd_timeout_s``.
"""
import threading
import time

import diagnostic_updater
import rospy
from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from mecanum_base.kinematics import WHEEL_NAMES
from mecanum_base.ros.base_node import RATE_TOLERANCE, wheel_vector
from mecanum_base.settings import SimBaseSettings
from mecanum_base.sim.wheel_sim import WheelSimulator
from mecanum_common.conversions import wrap_angle, yaw_to_quaternion
from mecanum_common.ros.node import make_updater, read_settings

# When the host falls this far behind the wall-clock schedule, the schedule is reset instead of
# running a burst of catch-up steps.
MAX_LAG_S = 0.25


class SimBaseNode:
    def __init__(self, sim: WheelSimulator, physics_rate_hz: float, publish_rate_hz: float,
                 publish_clock: bool, speed: float, wheel_cmd_timeout_s: float,
                 map_frame: str, base_frame: str):
        self.sim = sim
        self.step_ns = int(round(1e9 / physics_rate_hz))
        self.publish_every = max(1, int(round(physics_rate_hz / publish_rate_hz)))
        self.publish_clock = publish_clock
        self.speed = speed
        self.wheel_cmd_timeout_ns = int(wheel_cmd_timeout_s * 1e9)
        self.map_frame = map_frame
        self.base_frame = base_frame
        self.rejected_commands = 0
        self._lock = threading.Lock()
        self._command = None
        self._command_time_ns = None
        # Set before subscribing: commands arriving before the first step are stamped correctly.
        self._sim_time_ns = time.time_ns() if publish_clock else rospy.Time.now().to_nsec()
        self._stopped_for_timeout = False

        self.clock_pub = rospy.Publisher('/clock', Clock, queue_size=10) if publish_clock else None
        self.wheel_states_pub = rospy.Publisher('wheel_states', JointState, queue_size=10)
        self.truth_pub = rospy.Publisher('sim/ground_truth', Odometry, queue_size=10)
        self.diag_every = max(1, int(round(physics_rate_hz)))   # once per simulated second
        self._diag_wall = None
        self._diag_sim_ns = None
        self._achieved_speed = float('nan')
        self.lag_resets = 0
        self._last_diagnostics_stamp = rospy.Time(0)
        self.updater = make_updater('simulation')
        self.updater.add('simulated base', self.diagnose)
        # Measured on ROS time: in simulated Hz when the others follow this node's /clock.
        self.wheel_states_diagnostic = diagnostic_updater.HeaderlessTopicDiagnostic(
            '/wheel_states', self.updater, diagnostic_updater.FrequencyStatusParam(
                {'min': publish_rate_hz, 'max': publish_rate_hz}, RATE_TOLERANCE, 10))
        rospy.Subscriber('wheel_cmd', JointState, self.on_wheel_cmd, queue_size=10)

    def on_wheel_cmd(self, msg: JointState):
        speeds = wheel_vector(msg, 'velocity')
        if speeds is None:
            self.rejected_commands += 1
            rospy.logwarn_throttle(
                2.0, 'sim_base: rejected /wheel_cmd (needs finite velocities for %s); '
                'wheels stopped (%d rejected).' % (', '.join(WHEEL_NAMES), self.rejected_commands))
        with self._lock:
            self._command = speeds
            self._command_time_ns = (self._sim_time_ns if self.publish_clock
                                     else rospy.Time.now().to_nsec())

    def _apply_command(self, now_ns):
        with self._lock:
            cmd, stamp = self._command, self._command_time_ns
        stale = stamp is None or now_ns - stamp > self.wheel_cmd_timeout_ns
        if stale and stamp is not None and not self._stopped_for_timeout:
            rospy.logwarn('sim_base: no /wheel_cmd for %.2f s, stopping the wheels (as the '
                          'motor board would).', self.wheel_cmd_timeout_ns * 1e-9)
        self._stopped_for_timeout = stale and stamp is not None
        self.sim.set_command(None if stale else cmd)

    def run(self):
        if self.publish_clock:
            self._run_owning_clock()
        else:
            self._run_on_ros_time()

    def _run_owning_clock(self):
        start_ns = self._sim_time_ns
        self._publish_clock(start_ns)
        wall_per_step = self.step_ns * 1e-9 / self.speed
        schedule_origin = time.monotonic()
        step = 0
        while not rospy.is_shutdown():
            due = schedule_origin + (step + 1) * wall_per_step
            delay = due - time.monotonic()
            if delay > 0.0:
                time.sleep(delay)
            elif -delay > MAX_LAG_S:
                rospy.logwarn_throttle(
                    5.0, 'sim_base: cannot keep speed %.2f (%.2f s behind); the simulation runs '
                    'slower than requested.' % (self.speed, -delay))
                schedule_origin = time.monotonic() - (step + 1) * wall_per_step
                self.lag_resets += 1
            now_ns = start_ns + (step + 1) * self.step_ns
            self._step(now_ns, self.step_ns * 1e-9, step)
            step += 1

    def _run_on_ros_time(self):
        rate = rospy.Rate(1e9 / self.step_ns)
        last = rospy.Time.now()
        step = 0
        while not rospy.is_shutdown():
            try:
                rate.sleep()
            except rospy.ROSTimeMovedBackwardsException:
                last = rospy.Time.now()
                continue
            except rospy.ROSInterruptException:
                break
            now = rospy.Time.now()
            dt = (now - last).to_sec()
            last = now
            if dt <= 0.0:
                continue
            self._step(now.to_nsec(), min(dt, MAX_LAG_S), step)
            step += 1

    def _step(self, now_ns, dt, step):
        with self._lock:
            self._sim_time_ns = now_ns
        self._apply_command(now_ns)
        self.sim.step(dt)
        if self.clock_pub is not None:
            self._publish_clock(now_ns)
        if step % self.publish_every == 0:
            self._publish_state(rospy.Time(*divmod(now_ns, 1000000000)))
        if step % self.diag_every == 0:
            self._publish_diagnostics(now_ns)

    def _publish_diagnostics(self, now_ns):
        """Once per simulated second (this node may own the clock, so no ROS-time period)."""
        wall = time.monotonic()
        if self._diag_wall is not None and wall > self._diag_wall:
            self._achieved_speed = (now_ns - self._diag_sim_ns) * 1e-9 / (wall - self._diag_wall)
        self._diag_wall, self._diag_sim_ns = wall, now_ns
        if rospy.Time.now() > self._last_diagnostics_stamp:
            # The frequency task divides by the ROS time elapsed, which stands still until
            # this node's first /clock messages come back to it.
            self._last_diagnostics_stamp = rospy.Time.now()
            self.updater.force_update()

    def diagnose(self, stat: diagnostic_updater.DiagnosticStatusWrapper):
        stat.summary(DiagnosticStatus.OK, 'wheels stopped: no /wheel_cmd'
                     if self._stopped_for_timeout else 'running')
        stat.add('clock_owner', str(self.publish_clock))
        stat.add('requested_speed', '%g' % self.speed if self.publish_clock else 'ROS time')
        stat.add('achieved_speed', '%.2f' % self._achieved_speed)
        stat.add('schedule_resets', str(self.lag_resets))
        stat.add('rejected_wheel_cmd', str(self.rejected_commands))
        stat.add('x_m', '%.3f' % self.sim.x)
        stat.add('y_m', '%.3f' % self.sim.y)
        stat.add('yaw_rad', '%.3f' % self.sim.theta)
        return stat

    def _publish_clock(self, now_ns):
        msg = Clock()
        msg.clock = rospy.Time(*divmod(now_ns, 1000000000))
        self.clock_pub.publish(msg)

    def _publish_state(self, stamp):
        sim = self.sim
        states = JointState()
        states.header.stamp = stamp
        states.name = list(WHEEL_NAMES)
        states.velocity = [float(w) for w in sim.measured_wheel_speeds()]
        states.position = [float(a) for a in sim.wheel_angles]
        self.wheel_states_pub.publish(states)
        self.wheel_states_diagnostic.tick()

        truth = Odometry()
        truth.header.stamp = stamp
        truth.header.frame_id = self.map_frame
        truth.child_frame_id = self.base_frame
        truth.pose.pose.position.x = sim.x
        truth.pose.pose.position.y = sim.y
        _, _, qz, qw = yaw_to_quaternion(sim.theta)
        truth.pose.pose.orientation.z = qz
        truth.pose.pose.orientation.w = qw
        truth.twist.twist.linear.x = float(sim.body_twist[0])
        truth.twist.twist.linear.y = float(sim.body_twist[1])
        truth.twist.twist.angular.z = float(sim.body_twist[2])
        self.truth_pub.publish(truth)


def main():
    rospy.init_node('sim_base')
    settings = read_settings(SimBaseSettings)
    if settings.publish_clock and not rospy.get_param('/use_sim_time', False):
        rospy.logwarn('sim_base publishes /clock but /use_sim_time is not true: the other nodes '
                      'will ignore it and run on wall time.')
    sim = WheelSimulator(settings.geometry(), settings.wheel_sim(), settings.initial_x,
                         settings.initial_y, wrap_angle(settings.initial_yaw))
    node = SimBaseNode(sim, settings.physics_rate_hz, settings.publish_rate_hz,
                       settings.publish_clock, settings.speed, settings.wheel_cmd_timeout_s,
                       settings.map_frame, settings.base_frame)
    rospy.loginfo('sim_base: start pose (%.3f m, %.3f m, %.3f rad), wheel lag %.3f s, '
                  'physics %.0f Hz, %s.', settings.initial_x, settings.initial_y,
                  settings.initial_yaw, settings.time_constant_s, settings.physics_rate_hz,
                  'owning /clock at speed %.2f' % settings.speed if settings.publish_clock
                  else 'following ROS time')
    node.run()
