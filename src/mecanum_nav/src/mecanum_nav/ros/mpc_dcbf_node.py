"""mpc_dcbf node: the adapter of the navigator (``navigation.Navigator``) to ROS.

Inputs /robot/odometry, /obstacles, a goal (/move_base_simple/goal) or a reference (the
scenario's, or a nav_msgs/Path on ~path), the operator stop ~stop and /mission/start; outputs
/cmd_vel, ~predicted_path, ~reference_path, ~status, ~markers and /diagnostics (diagnostic_updater);
live tuning through dynamic_reconfigure (validated by the core's settings). A fleet robot
(~robot_address > 0) publishes its plan on /fleet/plan_<address> (mecanum_nav/FleetPlan) after
every step that ran the controller, and hands the plans of the robots in ~fleet_addresses to the
navigator (``navigation.shared_avoidance``).

Every decision (modes, refusals, holds and stops, the path layer, homotopy candidates, heading
acquisition, the stall watch, which obstacles count, staleness) is the navigator's: the node
converts messages into ``PoseEstimate`` / ``ObstacleReport`` / goals, calls ``Navigator.step``
once per control period on a timer, and publishes the ``NavigationCommand`` it returns.
"""
import math
import threading

import numpy as np
import rospy
from diagnostic_msgs.msg import DiagnosticStatus
from diagnostic_updater import FrequencyStatusParam, HeaderlessTopicDiagnostic
from geometry_msgs.msg import Point, PoseStamped, Twist
from nav_msgs.msg import Odometry, Path
from std_msgs.msg import Bool, Time
from visualization_msgs.msg import MarkerArray

from mecanum_common.conversions import quaternion_to_yaw, yaw_to_quaternion
from mecanum_common.ros.node import make_updater, or_exit, private_parameters, read_settings
from mecanum_nav.controller.mpc import MpcController
from mecanum_nav.msg import ControllerStatus, FleetPlan, ObstacleArray
from mecanum_nav.navigation.configuration import controller_settings, goal_tolerance_m
from mecanum_nav.navigation.modes import Action
from mecanum_nav.navigation.navigator import Navigator, ObstacleReport, PoseEstimate
from mecanum_nav.navigation.shared_avoidance import RobotPlan, plan_topic
from mecanum_nav.node_settings import MpcDcbfSettings
from mecanum_nav.obstacles import reported_obstacle
from mecanum_nav.ros import marker_msgs

NODE = 'mpc_dcbf'
# Settings that dynamic_reconfigure may change live (never structural ones).
TUNABLE = ('gamma', 'd_safe', 'v_max', 'omega_max', 'slack_weight')
WEIGHT_FIELDS = {'Q': ('q_x', 'q_y', 'q_theta'), 'R': ('r_v_long', 'r_v_lat', 'r_omega'),
                 'Q_terminal': ('qt_x', 'qt_y', 'qt_theta')}
YAW_VARIANCE_INDEX = 35   # (yaw, yaw) of the row-major 6 x 6 pose covariance


def pose_stamped(frame_id, stamp, x, y, theta):
    msg = PoseStamped()
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp
    msg.pose.position.x, msg.pose.position.y = float(x), float(y)
    q = yaw_to_quaternion(theta)
    msg.pose.orientation.x, msg.pose.orientation.y = q[0], q[1]
    msg.pose.orientation.z, msg.pose.orientation.w = q[2], q[3]
    return msg


def path_msg(frame_id, stamp, poses):
    msg = Path()
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp
    msg.poses = [pose_stamped(frame_id, stamp, p[0], p[1], p[2]) for p in poses]
    return msg


def plan_msg(frame_id, plan):
    """A FleetPlan message of a RobotPlan."""
    msg = FleetPlan()
    msg.header.frame_id = frame_id
    msg.header.stamp = rospy.Time.from_sec(plan.stamp)
    msg.address, msg.radius, msg.period = int(plan.address), plan.radius, plan.period_s
    msg.positions = [Point(x=float(x), y=float(y)) for x, y in plan.positions]
    return msg


def robot_plan(msg):
    """The RobotPlan of a FleetPlan message (ValueError: malformed)."""
    return RobotPlan(address=int(msg.address), stamp=msg.header.stamp.to_sec(),
                     period_s=float(msg.period), radius=float(msg.radius),
                     positions=[(p.x, p.y) for p in msg.positions])


def yaw_of(orientation):
    q = orientation
    return quaternion_to_yaw(q.x, q.y, q.z, q.w)


class MpcDcbfNode:
    """Adapter: messages in, one ``Navigator.step`` per control period, messages out."""

    def __init__(self, controller, options, scenario=None, goal_tolerance_m=None):
        self.options = options            # MpcDcbfSettings
        self.frame_id = options.frame_id
        self.lock = threading.RLock()
        self.navigator = Navigator(controller, options, goal_tolerance_m)
        self.pose = None                  # PoseEstimate of the last /robot/odometry
        self.report = None                # ObstacleReport of the last /obstacles
        self.malformed = 0                # malformed input (odometry, obstacles) ignored
        self.last_status = None
        self.diagnosis = (DiagnosticStatus.WARN, 'starting', '')   # level, message, safety

        self.pub_cmd = rospy.Publisher('cmd_vel', Twist, queue_size=2)
        self.pub_predicted = rospy.Publisher('~predicted_path', Path, queue_size=2)
        self.pub_reference = rospy.Publisher('~reference_path', Path, queue_size=1, latch=True)
        self.pub_status = rospy.Publisher('~status', ControllerStatus, queue_size=5)
        self.pub_markers = rospy.Publisher('~markers', MarkerArray, queue_size=2)
        self.plans = []                   # RobotPlans received since the last step
        self.pub_plan = None
        if options.robot_address > 0:
            self.pub_plan = rospy.Publisher(plan_topic(options.robot_address), FleetPlan,
                                            queue_size=2)
        for address in options.fleet_addresses:
            rospy.Subscriber(plan_topic(address), FleetPlan, self.on_plan, callback_args=address,
                             queue_size=4)
        rate_hz = options.control_rate_hz or 1.0 / self.settings.Ts
        self.updater = make_updater('mecanum_robot')
        self.updater.add('controller', self.diagnose)
        self.cmd_rate = {'min': 0.9 * rate_hz, 'max': 1.1 * rate_hz}
        self.cmd_diagnostic = HeaderlessTopicDiagnostic(
            '/cmd_vel', self.updater, FrequencyStatusParam(self.cmd_rate, 0.0, 10))
        rospy.Subscriber('robot/odometry', Odometry, self.on_odometry, queue_size=2)
        rospy.Subscriber('obstacles', ObstacleArray, self.on_obstacles, queue_size=2)
        rospy.Subscriber('move_base_simple/goal', PoseStamped, self.on_goal, queue_size=2)
        rospy.Subscriber('~path', Path, self.on_path, queue_size=1)
        rospy.Subscriber('~stop', Bool, self.on_stop, queue_size=1)
        if options.wait_for_mission_start:
            rospy.Subscriber('/mission/start', Time, self.on_mission_start, queue_size=1)

        if scenario is not None:
            self.navigator.load_scenario(scenario, options.wait_for_mission_start)
        if abs(rate_hz * self.settings.Ts - 1.0) > 0.05:
            rospy.logwarn('%s: control_rate_hz %.2f does not match the controller period Ts = '
                          '%.3f s: the prediction assumes one step per Ts', NODE, rate_hz,
                          self.settings.Ts)
        self.period_s = 1.0 / rate_hz
        self.marker_period_s = 1.0 / options.marker_rate_hz if options.marker_rate_hz > 0 \
            else 0.0
        self.markers_due = None           # sim time of the next ~markers [s]
        rospy.loginfo('%s: %s with solver %s, Ts %.3f s, N %d, control at %.1f Hz', NODE,
                      self.settings.controller, self.settings.solver, self.settings.Ts,
                      self.settings.N, rate_hz)
        self.timer = rospy.Timer(rospy.Duration(self.period_s), self.on_timer)

    @property
    def settings(self):
        return self.navigator.settings

    # -- inputs ---------------------------------------------------------------------------------

    def ignore(self, what):
        self.malformed += 1
        rospy.logwarn_throttle(5.0, '%s: ignoring %s' % (NODE, what))

    def on_odometry(self, msg):
        p = msg.pose.pose.position
        state = np.array([p.x, p.y, yaw_of(msg.pose.pose.orientation)])
        if not np.all(np.isfinite(state)):
            return self.ignore('non-finite /robot/odometry')
        if msg.header.frame_id and msg.header.frame_id.lstrip('/') != self.frame_id:
            return self.ignore('/robot/odometry in frame %r (expected %r)'
                               % (msg.header.frame_id, self.frame_id))
        c = msg.pose.covariance
        yaw_variance = c[YAW_VARIANCE_INDEX]
        # a NaN variance is no confidence at all
        yaw_std = math.sqrt(yaw_variance) if yaw_variance >= 0.0 else math.inf
        with self.lock:
            self.pose = PoseEstimate(rospy.Time.now().to_sec(), state, (c[0], c[1], c[6], c[7]),
                                     yaw_std if math.isfinite(yaw_std) else math.inf)

    def on_obstacles(self, msg):
        obstacles = []
        for o in msg.obstacles:
            values = (o.position.x, o.position.y, o.velocity.x, o.velocity.y, o.effective_radius)
            if not all(math.isfinite(v) for v in values) or o.effective_radius < 0:
                self.ignore('malformed obstacle %d' % o.id)
                continue
            # last_fix zero: not given (an older publisher), taken as fresh
            age = 0.0 if o.last_fix.is_zero() else (msg.header.stamp - o.last_fix).to_sec()
            obstacle = reported_obstacle(o.id, o.position.x, o.position.y, o.velocity.x,
                                         o.velocity.y, o.radius, o.effective_radius,
                                         o.is_static, o.velocity_covariance, age)
            if not math.isfinite(obstacle.velocity_std):
                self.ignore('the malformed velocity covariance of obstacle %d (using its '
                            'position only)' % o.id)
                obstacle.velocity_std = 0.0
            obstacles.append(obstacle)
        with self.lock:
            self.report = ObstacleReport(msg.header.stamp.to_sec(), rospy.Time.now().to_sec(),
                                         obstacles, [int(a) for a in msg.never_reported])

    def on_plan(self, msg, address):
        if msg.address != address:
            return self.ignore('a plan of robot %d on %s' % (msg.address, plan_topic(address)))
        if msg.header.frame_id and msg.header.frame_id.lstrip('/') != self.frame_id:
            return self.ignore('the plan of robot %d in frame %r (expected %r)'
                               % (address, msg.header.frame_id, self.frame_id))
        try:
            plan = robot_plan(msg)
        except ValueError as error:
            return self.ignore('the plan of robot %d: %s' % (address, error))
        with self.lock:
            self.plans.append(plan)

    def on_mission_start(self, msg):
        with self.lock:
            self.navigator.start_mission(msg.data.to_sec())

    def on_stop(self, msg):
        with self.lock:
            self.navigator.set_operator_stop(bool(msg.data))

    def on_goal(self, msg):
        p = msg.pose.position
        goal = np.array([p.x, p.y, yaw_of(msg.pose.orientation)])
        with self.lock:
            self.feed(rospy.Time.now())
            self.navigator.submit_goal(rospy.Time.now().to_sec(), goal, msg.header.frame_id)

    def on_path(self, msg):
        points = [(ps.pose.position.x, ps.pose.position.y) for ps in msg.poses]
        with self.lock:
            self.feed(rospy.Time.now())
            self.navigator.submit_path(rospy.Time.now().to_sec(), points, msg.header.frame_id)

    def feed(self, _now):
        """Hand the newest pose and obstacles to the navigator (goal checks between steps)."""
        if self.pose is not None:
            self.navigator.pose = self.pose
        if self.report is not None:
            self.navigator.report = self.report

    def apply_tuning(self, changes):
        with self.lock:
            return self.navigator.apply_tuning(changes)

    # -- the control step ------------------------------------------------------------------------

    def on_timer(self, _event):
        now = rospy.Time.now()
        with self.lock:
            pose, report = self.pose, self.report
            for plan in self.plans:
                self.navigator.receive_plan(plan)
            self.plans = []
            command = self.navigator.step(now.to_sec(), pose, report)
            if self.pub_plan is not None and self.navigator.plan is not None:
                self.pub_plan.publish(plan_msg(self.frame_id, self.navigator.plan))
            if command.replanned is not None:
                self.publish_reference_path(*command.replanned)
            self.publish_step(now, command)

    # -- outputs ---------------------------------------------------------------------------------

    def publish_step(self, now, command):
        """The one output path of every control step: command, status, path, markers and
        diagnostics."""
        cmd = Twist()
        cmd.linear.x, cmd.linear.y, cmd.angular.z = (float(v) for v in command.twist)
        self.pub_cmd.publish(cmd)
        self.cmd_diagnostic.tick()
        result = command.result
        if result is not None and self.pub_predicted.get_num_connections() > 0:
            # For RViz and tools: the 21-pose message is built only while someone listens.
            self.pub_predicted.publish(path_msg(self.frame_id, now, result.X))
        status = self.status_msg(now, command)
        self.pub_status.publish(status)
        self.last_status = status
        self.publish_markers(now, command, status)
        if result is not None and not result.success:
            message = 'solver fallback: %s' % result.status
        elif command.safety not in ('none', 'slack-later'):
            message = 'safety: %s' % command.safety
        else:
            message = ''
        message = '; '.join(m for m in (command.text, message) if m) or 'ok'
        level = int(command.level)
        changed = level != self.diagnosis[0]
        self.diagnosis = (level, message, command.safety)
        if changed:   # a change of level is news: do not wait for the period
            self.updater.force_update()
        else:
            self.updater.update()

    def publish_reference_path(self, reference, t_from=0.0):
        """~reference_path: the reference from time ``t_from`` [s] (a path planned at t: from
        there, not the samples before it, which all repeat its start) to its end."""
        duration = reference.duration() - t_from
        if math.isinf(duration):
            poses = [reference.final_pose()]
        else:
            n = int(min(max(duration, 0.0) / 0.1, 5000)) + 2
            poses = reference.sample(t_from, max(duration, 0.0) / (n - 1), n)
        self.pub_reference.publish(path_msg(self.frame_id, rospy.Time.now(), poses))

    def status_msg(self, now, command):
        msg = ControllerStatus()
        msg.header.stamp = now
        msg.header.frame_id = self.frame_id
        msg.mode = int(command.mode)
        msg.mode_name = command.mode.label
        msg.controller = self.settings.controller
        msg.solver = self.settings.solver
        msg.num_obstacles = len(command.obstacles)
        msg.distance_to_goal = command.distance_to_goal
        msg.safety = command.safety
        result = command.result
        if result is None:
            msg.success = False
            msg.solver_status = command.text or 'not solving'
            msg.min_barrier = float('inf')
        else:
            msg.success = bool(result.success)
            msg.solver_status = '%s (holding, barrier active; solver: %s)' % (
                command.text, result.status) if command.text and \
                command.reason.action == Action.HOLD else \
                ('%s (solver: %s)' % (command.text, result.status) if command.text
                 else str(result.status))
            msg.fallback_used = result.fallback is not None
            msg.solve_time = float(result.solve_time)
            msg.cost = float(result.cost)
            msg.max_slack = float(result.max_slack)
            msg.min_barrier = float(result.min_barrier)
            msg.num_active_constraints = int(result.num_active)
        return msg

    def diagnose(self, stat):
        """diagnostic_updater task 'mpc_dcbf: controller'."""
        level, message, safety = self.diagnosis
        stat.summary(level, message)
        s = self.settings
        nav = self.navigator
        yaw_std = nav.pose.yaw_std if nav.pose is not None else 0.0
        values = dict(mode=self.last_status.mode_name if self.last_status else 'starting',
                      safety=safety, controller=s.controller, solver=s.solver, gamma=s.gamma,
                      d_safe_m=s.d_safe, v_max_m_s=s.v_max, omega_max_rad_s=s.omega_max,
                      yaw_std_rad='%.3f' % yaw_std, operator_stop=nav.operator_stopped)
        values.update(nav.counts)
        values['errors'] = nav.counts['errors'] + self.malformed
        values['topology_switches'] = nav.topology_switches
        for key, value in values.items():
            stat.add(key, str(value))
        return stat

    def publish_markers(self, now, command, status):
        """~markers, at most every marker period (~marker_rate_hz: below the control rate, the
        MarkerArray is the node's largest message) and only while someone subscribes; each
        marker lives three marker periods."""
        if not self.options.publish_markers or self.pub_markers.get_num_connections() == 0:
            return
        t = now.to_sec()
        due = self.markers_due
        if due is not None and due - self.marker_period_s <= t < due:
            return
        self.markers_due = t + self.marker_period_s - 0.5 * self.period_s   # timer jitter
        self.pub_markers.publish(marker_msgs.navigation_markers(
            command, status, self.settings, self.navigator.reference, self.frame_id, now,
            3.0 * max(self.marker_period_s, self.period_s), self.options.prediction_marker_every))


def start_reconfigure(node):
    """dynamic_reconfigure server on ~ for gamma, d_safe, weights and speed limits."""
    from dynamic_reconfigure.server import Server
    from mecanum_nav.cfg import MpcDcbfConfig

    s = node.settings
    # Seed the server with the running settings so its first callback changes nothing.
    for name in TUNABLE:
        rospy.set_param('~' + name, float(getattr(s, name)))
    for field, names in WEIGHT_FIELDS.items():
        for name, value in zip(names, getattr(s, field)):
            rospy.set_param('~' + name, float(value))
    state = {'config': None}

    def callback(config, _level):
        changes = {name: float(config[name]) for name in TUNABLE
                   if float(config[name]) != float(getattr(node.settings, name))}
        for field, names in WEIGHT_FIELDS.items():
            values = tuple(float(config[n]) for n in names)
            if not np.allclose(values, getattr(node.settings, field)):
                changes[field] = values
        if changes:
            error = node.apply_tuning(changes)
            if error:   # report the running values back, so the GUI shows what is in force
                current = node.settings
                for name in TUNABLE:
                    config[name] = float(getattr(current, name))
                for field, names in WEIGHT_FIELDS.items():
                    for name, value in zip(names, getattr(current, field)):
                        config[name] = float(value)
        state['config'] = config
        return config

    return Server(MpcDcbfConfig, callback)


def main():
    rospy.init_node(NODE)
    options = read_settings(MpcDcbfSettings)
    settings, scenario = or_exit(controller_settings, options, rospy.get_name() + '/')
    tolerance = goal_tolerance_m(options, scenario, 'goal_tolerance_m' in private_parameters())
    controller = MpcController(settings)   # builds the CasADi problem once
    node = MpcDcbfNode(controller, options, scenario, tolerance)
    if options.dynamic_reconfigure:
        node.reconfigure = start_reconfigure(node)
    rospy.spin()
