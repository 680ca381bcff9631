"""mpc_dcbf node: runs the MPC-DCBF core (``controller.MpcController``) on a timer at the control
rate. Inputs /robot/odometry, /obstacles, a goal (/move_base_simple/goal) or a reference (the
scenario's, or a nav_msgs/Path on ~path); outputs /cmd_vel, ~predicted_path, ~reference_path,
~status, ~markers and /diagnostics. Stale inputs stop the robot; live tuning through
dynamic_reconfigure (validated by the core's settings)."""
import math
import os
import threading

import numpy as np
import rospy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry, Path
from std_msgs.msg import Time
from visualization_msgs.msg import Marker, MarkerArray

from mecanum_nav.ros import marker_msgs, node_util
from mecanum_nav import markers
from mecanum_nav.controller.mpc import MpcController
from mecanum_nav.controller.settings import ControllerSettings
from mecanum_nav.obstacles import ObstacleState
from mecanum_nav.msg import ControllerStatus, ObstacleArray
from mecanum_nav.obstacle_tracker import inflation
from mecanum_nav.reference import PathReference, SetpointReference

NODE = 'mpc_dcbf'
MODE_NAMES = {ControllerStatus.MODE_IDLE: 'idle', ControllerStatus.MODE_SETPOINT: 'setpoint',
              ControllerStatus.MODE_TRAJECTORY: 'trajectory',
              ControllerStatus.MODE_GOAL_REACHED: 'goal reached',
              ControllerStatus.MODE_STOPPED: 'stopped'}
# Settings that dynamic_reconfigure may change live (never structural ones).
TUNABLE = ('gamma', 'd_safe', 'v_max', 'omega_max', 'slack_weight')
WEIGHT_FIELDS = {'Q': ('q_x', 'q_y', 'q_theta'), 'R': ('r_v_long', 'r_v_lat', 'r_omega'),
                 'Q_terminal': ('qt_x', 'qt_y', 'qt_theta')}


def yaw_of(q):
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def wrap(angle):
    return math.atan2(math.sin(angle), math.cos(angle))


def pose_stamped(frame_id, stamp, x, y, theta):
    msg = PoseStamped()
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp
    msg.pose.position.x, msg.pose.position.y = float(x), float(y)
    msg.pose.orientation.z = math.sin(0.5 * theta)
    msg.pose.orientation.w = math.cos(0.5 * theta)
    return msg


def path_msg(frame_id, stamp, poses):
    msg = Path()
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp
    msg.poses = [pose_stamped(frame_id, stamp, p[0], p[1], p[2]) for p in poses]
    return msg


def read_options():
    """Node parameters (controller settings aside), validated; raises ParameterError."""
    p = node_util.param
    return dict(
        scenario=p('scenario', '', str),
        controller_config=p('controller_config', '', str),
        control_rate_hz=p('control_rate_hz', 0.0, float, lambda v: 0 <= v <= 200,
                          'in [0, 200] Hz (0 = 1 / Ts)'),
        odometry_timeout_s=p('odometry_timeout_s', 0.5, float, lambda v: v > 0, '> 0 s'),
        obstacles_timeout_s=p('obstacles_timeout_s', 0.5, float, lambda v: v > 0, '> 0 s'),
        require_obstacles=p('require_obstacles', True, bool),
        goal_tolerance_m=p('goal_tolerance_m', 0.05, float, lambda v: v > 0, '> 0 m'),
        goal_tolerance_rad=p('goal_tolerance_rad', 0.1, float, lambda v: v > 0, '> 0 rad'),
        frame_id=p('frame_id', 'map', str, lambda v: bool(v), 'non-empty'),
        wait_for_mission_start=p('wait_for_mission_start', False, bool),
        path_speed_m_s=p('path_speed_m_s', 0.2, float, lambda v: v > 0, '> 0 m/s'),
        robot_uncertainty_sigmas=p('robot_uncertainty_sigmas', 2.0, float, lambda v: v >= 0,
                                   '>= 0'),
        max_robot_inflation_m=p('max_robot_inflation_m', 0.05, float, lambda v: v >= 0,
                                '>= 0 m'),
        publish_markers=p('publish_markers', True, bool),
        prediction_marker_every=p('prediction_marker_every', 4, int, lambda v: v >= 1, '>= 1'),
        controller_overrides=p('controller_overrides', {}, dict))


def controller_settings(options):
    """ControllerSettings: the scenario's (file block over the defaults), else the file
    ~controller_config (e.g. config/controller.yaml) with the mapping ~controller over it, then
    ~controller_overrides; validated by the core."""
    scenario = None
    if options['scenario']:
        from mecanum_nav.scenario import load_scenario
        try:
            scenario = load_scenario(options['scenario'])
        except (OSError, ValueError) as error:
            raise node_util.ParameterError('parameter %s = %r: %s' % (
                rospy.resolve_name('~scenario'), options['scenario'], error))
        settings = scenario.controller
    else:
        block = {}
        path = options['controller_config']
        if path:
            # read here, not through the parameter server: YAML nulls (e.g. cbf_horizon: null)
            # cannot travel over XML-RPC
            import yaml
            try:
                with open(os.path.expanduser(path)) as stream:
                    block = yaml.safe_load(stream) or {}
            except (OSError, yaml.YAMLError) as error:
                raise node_util.ParameterError('parameter %s = %r: cannot read: %s' % (
                    rospy.resolve_name('~controller_config'), path, error))
        extra = rospy.get_param('~controller', {})
        if isinstance(block, dict) and isinstance(extra, dict):
            block = dict(block, **extra)
        else:
            block = extra if not isinstance(extra, dict) else block
        if not isinstance(block, dict):
            raise node_util.ParameterError('parameter %s = %r is invalid: accepted a mapping of '
                                           'ControllerSettings fields'
                                           % (rospy.resolve_name('~controller'), block))
        try:
            settings = ControllerSettings.from_dict(block)
        except (TypeError, ValueError) as error:
            raise node_util.ParameterError('parameter %s: %s'
                                           % (rospy.resolve_name('~controller'), error))
    if options['controller_overrides']:
        try:
            settings = settings.replace(**options['controller_overrides'])
        except (TypeError, ValueError) as error:
            raise node_util.ParameterError('parameter %s: %s' % (
                rospy.resolve_name('~controller_overrides'), error))
    try:
        settings.validate()
    except ValueError as error:
        raise node_util.ParameterError('controller settings: %s' % error)
    return settings, scenario


class MpcDcbfNode:
    def __init__(self, controller, options, scenario=None):
        self.controller = controller
        self.settings = controller.settings
        self.options = options
        self.frame_id = options['frame_id']
        self.lock = threading.RLock()
        self.odometry = None          # (stamp, state (3,))
        self.robot_covariance = (0.0, 0.0, 0.0, 0.0)   # x, y block of the odometry covariance
        self.robot_inflation_m = 0.0  # added to every obstacle radius for the robot's uncertainty
        self.obstacles_msg = None
        self.obstacles_received = None
        self.mission_start = None     # ROS time the reference's t = 0 refers to
        self.reference = None
        self.mode = ControllerStatus.MODE_IDLE
        self.stop_reason = ''
        self.goal_reported = False
        self.goal_tolerance_m = options['goal_tolerance_m']
        self.goal_tolerance_rad = options['goal_tolerance_rad']
        self.counts = dict(steps=0, fallbacks=0, failures=0, stale_stops=0, rejected_goals=0,
                           errors=0)
        self.last_error_level = node_util.OK
        self.last_result = None
        self.last_stale = ''
        self.stale_since = None        # ROS time the current stop for stale inputs began
        self.last_diagnostics = rospy.Time(0)

        self.pub_cmd = rospy.Publisher('/cmd_vel', Twist, queue_size=2)
        self.pub_predicted = rospy.Publisher('~predicted_path', Path, queue_size=2)
        self.pub_reference = rospy.Publisher('~reference_path', Path, queue_size=1, latch=True)
        self.pub_status = rospy.Publisher('~status', ControllerStatus, queue_size=5)
        self.pub_markers = rospy.Publisher('~markers', MarkerArray, queue_size=2)
        self.pub_diagnostics = rospy.Publisher('/diagnostics', DiagnosticArray, queue_size=5)
        rospy.Subscriber('/robot/odometry', Odometry, self.on_odometry, queue_size=2)
        rospy.Subscriber('/obstacles', ObstacleArray, self.on_obstacles, queue_size=2)
        rospy.Subscriber('/move_base_simple/goal', PoseStamped, self.on_goal, queue_size=2)
        rospy.Subscriber('~path', Path, self.on_path, queue_size=1)
        if options['wait_for_mission_start']:
            rospy.Subscriber('/mission/start', Time, self.on_mission_start, queue_size=1)

        if scenario is not None:
            self.set_reference(scenario.reference(), 'scenario %s' % scenario.name,
                               start_now=False)
        rate_hz = options['control_rate_hz'] or 1.0 / self.settings.Ts
        if abs(rate_hz * self.settings.Ts - 1.0) > 0.05:
            rospy.logwarn('%s: control_rate_hz %.2f does not match the controller period Ts = '
                          '%.3f s: the prediction assumes one step per Ts', NODE, rate_hz,
                          self.settings.Ts)
        self.period_s = 1.0 / rate_hz
        rospy.loginfo('%s: %s with solver %s, Ts %.3f s, N %d, control at %.1f Hz', NODE,
                      self.settings.controller, self.settings.solver, self.settings.Ts,
                      self.settings.N, rate_hz)
        self.timer = rospy.Timer(rospy.Duration(self.period_s), self.on_timer)

    # -- inputs ---------------------------------------------------------------------------------

    def on_odometry(self, msg):
        p = msg.pose.pose.position
        theta = yaw_of(msg.pose.pose.orientation)
        state = np.array([p.x, p.y, theta])
        if not np.all(np.isfinite(state)):
            self.counts['errors'] += 1
            rospy.logwarn_throttle(5.0, '%s: ignoring non-finite /robot/odometry' % NODE)
            return
        if msg.header.frame_id and msg.header.frame_id.lstrip('/') != self.frame_id:
            self.counts['errors'] += 1
            rospy.logwarn_throttle(5.0, '%s: ignoring /robot/odometry in frame %r (expected %r)'
                                   % (NODE, msg.header.frame_id, self.frame_id))
            return
        c = msg.pose.covariance
        with self.lock:
            self.odometry = (rospy.Time.now(), state)
            self.robot_covariance = (c[0], c[1], c[6], c[7])

    def on_obstacles(self, msg):
        with self.lock:
            self.obstacles_msg = msg
            self.obstacles_received = rospy.Time.now()

    def on_mission_start(self, msg):
        with self.lock:
            if self.mission_start is None:
                self.mission_start = msg.data
                rospy.loginfo('%s: mission starts at t = %.2f s', NODE, msg.data.to_sec())

    def on_goal(self, msg):
        p = msg.pose.position
        goal = np.array([p.x, p.y, yaw_of(msg.pose.orientation)])
        reason = self.goal_problem(msg.header.frame_id, goal)
        with self.lock:
            if reason:
                self.counts['rejected_goals'] += 1
                self.reference = None
                self.mode = ControllerStatus.MODE_STOPPED
                self.stop_reason = 'goal rejected: %s' % reason
                rospy.logerr('%s: rejected goal (%.2f, %.2f, %.2f rad): %s. Holding position.',
                             NODE, goal[0], goal[1], goal[2], reason)
                return
            rospy.loginfo('%s: new goal (%.2f, %.2f, %.2f rad)', NODE, *goal)
            self.set_reference(SetpointReference(goal), 'goal', start_now=True)

    def on_path(self, msg):
        points = [(ps.pose.position.x, ps.pose.position.y) for ps in msg.poses]
        if len(points) < 2 or not np.all(np.isfinite(points)):
            rospy.logerr('%s: rejected ~path with %d poses: needs >= 2 finite poses', NODE,
                         len(points))
            return
        for x, y in points:
            reason = self.goal_problem(msg.header.frame_id, np.array([x, y, 0.0]),
                                       check_obstacles=False)
            if reason:
                rospy.logerr('%s: rejected ~path: point (%.2f, %.2f): %s', NODE, x, y, reason)
                return
        with self.lock:
            heading = float(self.odometry[1][2]) if self.odometry else 0.0
        reference = PathReference.waypoints(np.array(points), self.options['path_speed_m_s'],
                                            heading=heading)
        with self.lock:
            self.set_reference(reference, 'path of %d points' % len(points), start_now=True)

    def goal_problem(self, frame_id, goal, check_obstacles=True):
        """Why a goal cannot be accepted ('' when it can)."""
        if frame_id and frame_id.lstrip('/') != self.frame_id:
            return 'frame %r is not %r' % (frame_id, self.frame_id)
        if not np.all(np.isfinite(goal)):
            return 'not finite'
        x_min, x_max, y_min, y_max = self.settings.arena
        if not (x_min <= goal[0] <= x_max and y_min <= goal[1] <= y_max):
            return 'outside the arena x in [%.2f, %.2f], y in [%.2f, %.2f] m' % (
                x_min, x_max, y_min, y_max)
        if check_obstacles:
            for obstacle in self.current_obstacles(rospy.Time.now()):
                needed = obstacle.radius + self.settings.robot_radius + self.settings.d_safe
                distance = math.hypot(goal[0] - obstacle.x, goal[1] - obstacle.y)
                if distance < needed:
                    return 'inside the safety circle of obstacle %d (%.2f m from its centre, ' \
                           'needs %.2f m)' % (obstacle.id, distance, needed)
        return ''

    def set_reference(self, reference, label, start_now):
        self.reference = reference
        self.reference_label = label
        self.goal_reported = False
        self.stop_reason = ''
        self.controller.reset()
        if start_now or not self.options['wait_for_mission_start']:
            self.mission_start = None if not start_now else rospy.Time.now()
        self.mode = ControllerStatus.MODE_SETPOINT if math.isinf(reference.duration()) \
            else ControllerStatus.MODE_TRAJECTORY
        self.publish_reference_path(reference)

    def publish_reference_path(self, reference):
        duration = reference.duration()
        if math.isinf(duration):
            poses = [reference.final_pose()]
        else:
            n = int(min(duration / 0.1, 5000)) + 2
            poses = reference.sample(0.0, duration / (n - 1), n)
        self.pub_reference.publish(path_msg(self.frame_id, rospy.Time.now(), poses))

    def current_obstacles(self, now):
        """ObstacleStates extrapolated to ``now`` at constant velocity; radius = the tracker's
        effective radius plus the robot's own position uncertainty (robot_uncertainty_sigmas)."""
        msg = self.obstacles_msg
        if msg is None:
            return []
        dt = min(max((now - msg.header.stamp).to_sec(), 0.0), self.options['obstacles_timeout_s'])
        result = []
        for o in msg.obstacles:
            values = (o.position.x, o.position.y, o.velocity.x, o.velocity.y, o.effective_radius)
            if not all(math.isfinite(v) for v in values) or o.effective_radius < 0:
                self.counts['errors'] += 1
                rospy.logwarn_throttle(5.0, '%s: ignoring malformed obstacle %d' % (NODE, o.id))
                continue
            result.append(ObstacleState(
                x=o.position.x + o.velocity.x * dt, y=o.position.y + o.velocity.y * dt,
                vx=o.velocity.x, vy=o.velocity.y,
                radius=max(o.effective_radius, o.radius) + self.robot_inflation_m,
                id=int(o.id), is_static=bool(o.is_static)))
        return result

    # -- live tuning ----------------------------------------------------------------------------

    def apply_tuning(self, changes):
        """Apply validated setting changes; returns '' or the error (settings then unchanged)."""
        with self.lock:
            try:
                self.controller.update_settings(**changes)
            except (TypeError, ValueError) as error:
                rospy.logerr('%s: rejected tuning %s: %s', NODE, changes, error)
                return str(error)
            self.settings = self.controller.settings
            rospy.loginfo('%s: tuning applied: %s', NODE, changes)
            return ''

    # -- the control step ------------------------------------------------------------------------

    def stale_input(self, now):
        if self.odometry is None:
            return 'no /robot/odometry received yet'
        age = (now - self.odometry[0]).to_sec()
        if age > self.options['odometry_timeout_s']:
            return "Haven't received /robot/odometry for %.1f s" % age
        if self.options['require_obstacles']:
            if self.obstacles_received is None:
                return 'no /obstacles received yet'
            age = (now - self.obstacles_received).to_sec()
            if age > self.options['obstacles_timeout_s']:
                return "Haven't received /obstacles for %.1f s" % age
        return ''

    def on_timer(self, _event):
        try:
            with self.lock:
                self.control_step(rospy.Time.now())
        except Exception as error:   # never die with the wheels turning: stop and report
            self.counts['errors'] += 1
            self.pub_cmd.publish(Twist())
            rospy.logerr_throttle(2.0, '%s: control step failed: %r; commanding zero' %
                                  (NODE, error))

    def control_step(self, now):
        stale = self.stale_input(now)
        if stale:
            self.pub_cmd.publish(Twist())
            if self.stale_since is None:
                self.stale_since = now
            if stale != self.last_stale and stale.startswith('Haven'):
                self.counts['stale_stops'] += 1
            self.last_stale = stale
            if stale.startswith('Haven'):
                rospy.logerr_throttle(2.0, '%s: %s. Stopping robot until it continues.'
                                      % (NODE, stale))
            else:   # start-up: not an error yet
                rospy.logwarn_throttle(10.0, '%s: waiting for inputs (%s); commanding zero'
                                       % (NODE, stale))
            self.publish_status(now, None, stale_reason=stale)
            self.publish_diagnostics(now, node_util.ERROR, stale)
            return
        if self.stale_since is not None:
            # A trajectory's clock pauses while the robot is held: it resumes where it stopped
            # instead of chasing a reference that ran on (and cutting corners to catch up).
            if self.mission_start is not None and self.mode == ControllerStatus.MODE_TRAJECTORY:
                self.mission_start += now - self.stale_since
            self.stale_since = None
        if self.last_stale:
            rospy.loginfo('%s: inputs are back, resuming', NODE)
            self.last_stale = ''
            self.controller.reset()
        state = self.odometry[1]
        self.robot_inflation_m = inflation(self.robot_covariance,
                                           self.options['robot_uncertainty_sigmas'],
                                           self.options['max_robot_inflation_m'])
        obstacles = self.current_obstacles(now)
        if self.reference is None or self.mode in (ControllerStatus.MODE_GOAL_REACHED,
                                                   ControllerStatus.MODE_STOPPED):
            self.pub_cmd.publish(Twist())
            self.publish_status(now, None, state=state, obstacles=obstacles)
            self.publish_markers(now, state, None, obstacles)
            self.publish_diagnostics(now, node_util.WARN if self.stop_reason else node_util.OK,
                                     self.stop_reason or MODE_NAMES[self.mode])
            return
        if self.options['wait_for_mission_start'] and self.mission_start is None:
            self.pub_cmd.publish(Twist())
            self.publish_status(now, None, state=state, obstacles=obstacles)
            self.publish_diagnostics(now, node_util.OK, 'waiting for /mission/start')
            return
        if self.mission_start is None:
            self.mission_start = now
        t = (now - self.mission_start).to_sec()
        s = self.settings
        x_ref = self.reference.sample(max(t, 0.0), s.Ts, s.N + 1)
        result = self.controller.step(state, x_ref, obstacles)
        self.counts['steps'] += 1
        if not result.success:
            self.counts['fallbacks'] += 1
            rospy.logwarn_throttle(2.0, '%s: solver failed (%s), fallback %s; %d fallbacks so far'
                                   % (NODE, result.status, result.fallback,
                                      self.counts['fallbacks']))
        u = np.asarray(result.u, dtype=float)
        if u.shape != (3,) or not np.all(np.isfinite(u)):
            self.counts['failures'] += 1
            u = np.zeros(3)
        cmd = Twist()
        cmd.linear.x, cmd.linear.y, cmd.angular.z = float(u[0]), float(u[1]), float(u[2])
        final = self.reference.final_pose()
        finished = math.isinf(self.reference.duration()) or self.reference.is_finished(t)
        reached = finished and \
            math.hypot(state[0] - final[0], state[1] - final[1]) <= self.goal_tolerance_m and \
            abs(wrap(state[2] - final[2])) <= self.goal_tolerance_rad
        if reached:
            cmd = Twist()
            self.mode = ControllerStatus.MODE_GOAL_REACHED
            if not self.goal_reported:
                self.goal_reported = True
                rospy.loginfo('%s: goal reached (%s) at (%.3f, %.3f, %.3f rad) after %.1f s; '
                              'stopping', NODE, self.reference_label, state[0], state[1],
                              state[2], t)
        self.pub_cmd.publish(cmd)
        self.last_result = result
        self.pub_predicted.publish(path_msg(self.frame_id, now, result.X))
        self.publish_status(now, result, state=state, obstacles=obstacles, x_ref=x_ref)
        self.publish_markers(now, state, result, obstacles)
        level = node_util.OK if result.success else node_util.WARN
        self.publish_diagnostics(now, level, 'ok' if result.success else
                                 'solver fallback: %s' % result.status)

    # -- outputs ---------------------------------------------------------------------------------

    def distance_to_goal(self, state, x_ref=None):
        if state is None or self.reference is None:
            return float('nan')
        target = x_ref[0] if x_ref is not None and self.mode == \
            ControllerStatus.MODE_TRAJECTORY else self.reference.final_pose()
        return math.hypot(state[0] - target[0], state[1] - target[1])

    def publish_status(self, now, result, state=None, obstacles=(), x_ref=None, stale_reason=''):
        msg = ControllerStatus()
        msg.header.stamp = now
        msg.header.frame_id = self.frame_id
        mode = ControllerStatus.MODE_STOPPED if stale_reason else self.mode
        msg.mode = mode
        msg.mode_name = MODE_NAMES[mode]
        msg.controller = self.settings.controller
        msg.solver = self.settings.solver
        msg.num_obstacles = len(obstacles)
        msg.distance_to_goal = self.distance_to_goal(state, x_ref)
        if result is None:
            msg.success = not stale_reason and not self.stop_reason
            msg.solver_status = stale_reason or self.stop_reason or 'not solving (%s)' % \
                MODE_NAMES[mode]
            msg.min_barrier = float('inf')
        else:
            msg.success = bool(result.success)
            msg.solver_status = str(result.status)
            msg.fallback_used = result.fallback is not None
            msg.solve_time = float(result.solve_time)
            msg.cost = float(result.cost)
            msg.max_slack = float(result.max_slack)
            msg.min_barrier = float(result.min_barrier)
            msg.num_active_constraints = int(result.num_active)
        self.pub_status.publish(msg)
        self.last_status = msg

    def publish_markers(self, now, state, result, obstacles):
        if not self.options['publish_markers'] or self.pub_markers.get_num_connections() == 0:
            return
        s = self.settings
        lifetime = 3.0 * self.period_s
        frame = self.frame_id
        out = [marker_msgs.delete_all(frame, now),
               marker_msgs.line_strip(markers.NS_ARENA, 0, markers.arena_points(s.arena),
                                      markers.COLOURS['arena'], 0.02, frame, now, 0.0)]
        out[-1].lifetime = rospy.Duration(0)   # redrawn every step anyway; DELETEALL clears it
        if state is not None:
            out.append(marker_msgs.line_strip(
                markers.NS_FOOTPRINT, 0, markers.footprint_points(*state),
                markers.COLOURS['footprint'], 0.015, frame, now, lifetime, z=0.05))
        if result is not None and len(obstacles) == np.asarray(result.h).shape[-1]:
            states = markers.barrier_states(result.h, result.active, result.slack)
        else:
            states = [markers.INACTIVE] * len(obstacles)
        for obstacle, state_name in zip(obstacles, states):
            radius = markers.safety_radius(obstacle.radius, s.robot_radius, s.d_safe)
            out.append(marker_msgs.line_strip(
                markers.NS_SAFETY, obstacle.id, markers.circle_points(obstacle.x, obstacle.y,
                                                                      radius),
                markers.COLOURS[state_name], 0.02, frame, now, lifetime, z=0.03))
            if not obstacle.is_static and math.hypot(obstacle.vx, obstacle.vy) > 1e-6:
                for k, x, y in markers.predicted_obstacle_positions(
                        obstacle.x, obstacle.y, obstacle.vx, obstacle.vy, s.Ts, s.N,
                        self.options['prediction_marker_every']):
                    out.append(marker_msgs.disc(
                        markers.NS_PREDICTED_OBSTACLES, obstacle.id * 1000 + k, x, y,
                        obstacle.radius, markers.COLOURS['prediction'], frame, now, lifetime,
                        height=0.01, alpha=markers.fade_alpha(k, s.N)))
        if self.reference is not None:
            goal = self.reference.final_pose()
            arrow = marker_msgs.base_marker(markers.NS_GOAL, 0, Marker.ARROW, frame, now,
                                            lifetime)
            arrow.pose = pose_stamped(frame, now, *goal).pose
            arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.25, 0.04, 0.04
            arrow.color = marker_msgs.colour(markers.COLOURS['goal'])
            out.append(arrow)
        status = getattr(self, 'last_status', None)
        if state is not None and status is not None:
            content = markers.status_text(
                status.mode_name, status.min_barrier, status.solve_time, status.success or
                result is None, status.solver_status if status.fallback_used else None,
                status.num_active_constraints, status.num_obstacles, status.distance_to_goal)
            out.append(marker_msgs.text(markers.NS_STATUS_TEXT, 0, state[0], state[1] + 0.45,
                                        0.3, content, frame, now, lifetime))
        self.pub_markers.publish(MarkerArray(markers=out))

    def publish_diagnostics(self, now, level, message):
        if (now - self.last_diagnostics).to_sec() < 1.0 and now >= self.last_diagnostics and \
                level == self.last_error_level:
            return
        self.last_diagnostics = now
        self.last_error_level = level
        s = self.settings
        node_util.publish_diagnostics(self.pub_diagnostics, [node_util.diagnostic(
            '%s: controller' % NODE, level, message, hardware_id='mecanum_robot',
            mode=MODE_NAMES[self.mode], controller=s.controller, solver=s.solver,
            gamma=s.gamma, d_safe_m=s.d_safe, v_max_m_s=s.v_max, omega_max_rad_s=s.omega_max,
            **self.counts)], now)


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
    try:
        options = read_options()
        settings, scenario = controller_settings(options)
        if options['scenario']:
            goal_tolerance_set = rospy.has_param('~goal_tolerance_m')
            if not goal_tolerance_set:
                options['goal_tolerance_m'] = max(scenario.goal_tolerance_m,
                                                  options['goal_tolerance_m'])
    except ValueError as error:
        node_util.exit_on_parameter_error(NODE, error)
    controller = MpcController(settings)   # builds the CasADi problem once
    node = MpcDcbfNode(controller, options, scenario)
    if node_util.param('dynamic_reconfigure', True, bool):
        node.reconfigure = start_reconfigure(node)
    rospy.spin()
