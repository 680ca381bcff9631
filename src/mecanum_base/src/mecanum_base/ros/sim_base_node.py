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

import rospy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from mecanum_base.ros import ros_params
from mecanum_base.ros.base_node import wheel_vector, yaw_to_quaternion
from mecanum_base.kinematics import WHEEL_NAMES, wrap_angle
from mecanum_base.sim.wheel_sim import WheelSimSettings, WheelSimulator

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
        self.wheel_states_pub = rospy.Publisher('/wheel_states', JointState, queue_size=10)
        self.truth_pub = rospy.Publisher('/sim/ground_truth', Odometry, queue_size=10)
        self.diag_pub = rospy.Publisher('/diagnostics', DiagnosticArray, queue_size=5)
        self.diag_every = max(1, int(round(physics_rate_hz)))   # once per simulated second
        self._diag_wall = None
        self._diag_sim_ns = None
        self.lag_resets = 0
        rospy.Subscriber('/wheel_cmd', JointState, self.on_wheel_cmd, queue_size=10)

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
        wall = time.monotonic()
        achieved = float('nan')
        if self._diag_wall is not None and wall > self._diag_wall:
            achieved = (now_ns - self._diag_sim_ns) * 1e-9 / (wall - self._diag_wall)
        self._diag_wall, self._diag_sim_ns = wall, now_ns
        status = DiagnosticStatus()
        status.name = '%s: simulated base' % rospy.get_name().lstrip('/')
        status.hardware_id = 'simulation'
        status.level = DiagnosticStatus.OK
        status.message = 'wheels stopped: no /wheel_cmd' if self._stopped_for_timeout else 'running'
        values = [('clock_owner', str(self.publish_clock)),
                  ('requested_speed', '%g' % self.speed if self.publish_clock else 'ROS time'),
                  ('achieved_speed', '%.2f' % achieved),
                  ('schedule_resets', str(self.lag_resets)),
                  ('rejected_wheel_cmd', str(self.rejected_commands)),
                  ('x_m', '%.3f' % self.sim.x), ('y_m', '%.3f' % self.sim.y),
                  ('yaw_rad', '%.3f' % self.sim.theta)]
        status.values = [KeyValue(key=k, value=v) for k, v in values]
        array = DiagnosticArray()
        array.header.stamp = rospy.Time(*divmod(now_ns, 1000000000))
        array.status = [status]
        self.diag_pub.publish(array)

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
    try:
        geometry = ros_params.get_geometry()
        d = WheelSimSettings()
        settings = WheelSimSettings(
            time_constant_s=ros_params.get_float('time_constant_s', d.time_constant_s, 0.0, 10.0),
            max_wheel_speed_rad_s=geometry.max_wheel_speed_rad_s,
            process_noise_std_rad_s=ros_params.get_float(
                'process_noise_std_rad_s', d.process_noise_std_rad_s, 0.0, 100.0),
            encoder_noise_std_rad_s=ros_params.get_float(
                'encoder_noise_std_rad_s', d.encoder_noise_std_rad_s, 0.0, 100.0),
            seed=ros_params.get_int('seed', d.seed, 0)).validate()
        x0 = ros_params.get_float('initial_x', 0.0)
        y0 = ros_params.get_float('initial_y', 0.0)
        yaw0 = ros_params.get_float('initial_yaw', 0.0)
        physics_rate_hz = ros_params.get_float('physics_rate_hz', 100.0, 10.0, 2000.0)
        publish_rate_hz = ros_params.get_float('publish_rate_hz', 50.0, 1.0, physics_rate_hz)
        publish_clock = ros_params.get_bool('publish_clock', True)
        speed = ros_params.get_float('speed', 1.0, 0.01, 100.0)
        timeout = ros_params.get_float('wheel_cmd_timeout_s', 0.5, 0.0, 10.0,
                                       low_inclusive=False)
        map_frame = ros_params.get_str('map_frame', 'map')
        base_frame = ros_params.get_str('base_frame', 'base_link')
    except ros_params.ParameterError as exc:
        ros_params.fail(exc)
    if publish_clock and not rospy.get_param('/use_sim_time', False):
        rospy.logwarn('sim_base publishes /clock but /use_sim_time is not true: the other nodes '
                      'will ignore it and run on wall time.')
    sim = WheelSimulator(geometry, settings, x0, y0, wrap_angle(yaw0))
    node = SimBaseNode(sim, physics_rate_hz, publish_rate_hz, publish_clock, speed, timeout,
                       map_frame, base_frame)
    rospy.loginfo('sim_base: start pose (%.3f m, %.3f m, %.3f rad), wheel lag %.3f s, '
                  'physics %.0f Hz, %s.', x0, y0, yaw0, settings.time_constant_s,
                  physics_rate_hz, 'owning /clock at speed %.2f' % speed if publish_clock
                  else 'following ROS time')
    node.run()
