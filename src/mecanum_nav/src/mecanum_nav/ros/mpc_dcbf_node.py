"""mpc_dcbf node: runs the MPC-DCBF core (``controller.MpcController``) on a timer at the control
rate. Inputs /robot/odometry, /obstacles, a goal (/move_base_simple/goal) or a reference (the
scenario's, or a nav_msgs/Path on ~path), the operator stop ~stop; outputs /cmd_vel,
~predicted_path, ~reference_path, ~status, ~markers and /diagnostics (diagnostic_updater); live
tuning through dynamic_reconfigure (validated by the core's settings).

Every control step ends in one of three ways, each publishing command, status, markers and
diagnostics through :meth:`MpcDcbfNode.publish_step`:

- track: the reference drives the controller;
- hold(reason): nothing to track (idle, goal reached, rejected goal, waiting for the mission,
  heading uncertain, obstacles briefly stale): the controller holds a set-point (the goal once
  reached, else the pose where the hold began) with the D-CBF constraints active, so the robot
  yields to an obstacle and comes back;
- stop(reason): zero command without the controller, only when the pose is unknown (no or stale
  /robot/odometry), the obstacles are unknown for longer than the grace, or the operator stopped.

A goal from /move_base_simple/goal (or a scenario with ``planner: {enabled: true}``) goes through
the path layer (``planning.layer.PathLayer``): the reference is a path around the static
obstacles, replanned on changes and stalls; no collision-free path refuses the goal. While the
heading is uncertain and there is a goal to go to, the node makes short straight heading-
acquisition moves (``heading_acquisition``) when the whole disc it can reach is clear.
"""
import math
import re
import threading

import numpy as np
import rospy
from diagnostic_msgs.msg import DiagnosticStatus
from diagnostic_updater import FrequencyStatusParam, HeaderlessTopicDiagnostic
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry, Path
from std_msgs.msg import Bool, Time
from visualization_msgs.msg import Marker, MarkerArray

from mecanum_common.conversions import angle_difference, quaternion_to_yaw, yaw_to_quaternion
from mecanum_common.ros.node import make_updater, or_exit, private_parameters, read_settings
from mecanum_common.settings import ParameterError
from mecanum_nav import markers
from mecanum_nav.controller.mpc import MpcController
from mecanum_nav.controller.settings import ControllerSettings
from mecanum_nav.msg import ControllerStatus, ObstacleArray
from mecanum_nav.node_settings import MpcDcbfSettings
from mecanum_nav.obstacle_tracker import inflation
from mecanum_nav.obstacles import ObstacleState, worst_axis_std
from mecanum_nav.heading_acquisition import AcquisitionSettings, HeadingAcquisition
from mecanum_nav.planning.layer import STATE_STALLED, PathLayer
from mecanum_nav.planning.settings import PathLayerSettings
from mecanum_nav.reference import PathReference, SetpointReference
from mecanum_nav.ros import marker_msgs

NODE = 'mpc_dcbf'
MODE_NAMES = {ControllerStatus.MODE_IDLE: 'idle', ControllerStatus.MODE_SETPOINT: 'setpoint',
              ControllerStatus.MODE_TRAJECTORY: 'trajectory',
              ControllerStatus.MODE_GOAL_REACHED: 'goal reached',
              ControllerStatus.MODE_STOPPED: 'stopped',
              ControllerStatus.MODE_STALLED: 'stalled'}
# Settings that dynamic_reconfigure may change live (never structural ones).
TUNABLE = ('gamma', 'd_safe', 'v_max', 'omega_max', 'slack_weight')
WEIGHT_FIELDS = {'Q': ('q_x', 'q_y', 'q_theta'), 'R': ('r_v_long', 'r_v_lat', 'r_omega'),
                 'Q_terminal': ('qt_x', 'qt_y', 'qt_theta')}
# /diagnostics level of each safety mechanism (ControllerStatus.safety) that acted on a step.
SAFETY_LEVELS = {'none': DiagnosticStatus.OK, 'slack-later': DiagnosticStatus.OK,
                 'slack-now': DiagnosticStatus.WARN, 'fallback-plan': DiagnosticStatus.WARN,
                 'fallback-stop': DiagnosticStatus.WARN, 'unsafe': DiagnosticStatus.ERROR}
OPERATOR_STOP = 'operator stop'
HEADING_UNCERTAIN = 'heading uncertain'
STALE_PREFIX = "Haven't received"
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


def yaw_of(orientation):
    q = orientation
    return quaternion_to_yaw(q.x, q.y, q.z, q.w)


def controller_parameter_error(parameter, value, error, namespace):
    """ParameterError for a ControllerSettings ValueError, naming the field when the message
    starts with one that ``value`` (a mapping of fields) sets."""
    text = str(error)
    match = re.match(r'(?:unknown controller setting\(s\) \[\')?([A-Za-z_]\w*)', text)
    if isinstance(value, dict) and match and match.group(1) in value:
        field = match.group(1)
        return ParameterError('%s.%s' % (parameter, field), value[field],
                              'a valid ControllerSettings value (%s)' % text, namespace)
    return ParameterError(parameter, value, 'valid ControllerSettings fields (%s)' % text,
                          namespace)


def controller_settings(options, namespace=''):
    """ControllerSettings: the scenario's (file block over the defaults), else the file
    ``controller_config`` (e.g. config/controller.yaml) with the mapping ``controller`` over it,
    then ``controller_overrides``; validated by the core. Raises ParameterError."""
    scenario = None
    if options.scenario:
        from mecanum_nav.scenario import scenario_parameter
        scenario = scenario_parameter(options.scenario, namespace)
        settings = scenario.controller
    else:
        block = {}
        if options.controller_config:
            # read here, not through the parameter server: YAML nulls (e.g. cbf_horizon: null)
            # cannot travel over XML-RPC
            import os
            import yaml
            try:
                with open(os.path.expanduser(options.controller_config)) as stream:
                    block = yaml.safe_load(stream) or {}
            except (OSError, yaml.YAMLError) as error:
                raise ParameterError('controller_config', options.controller_config,
                                     'a readable YAML file (cannot read: %s)' % error, namespace)
            if not isinstance(block, dict):
                raise ParameterError('controller_config', options.controller_config,
                                     'a YAML file holding a mapping of ControllerSettings fields',
                                     namespace)
        block = dict(block, **options.controller)
        try:
            settings = ControllerSettings.from_dict(block)
        except (TypeError, ValueError) as error:
            raise controller_parameter_error('controller', block, error, namespace)
    if options.controller_overrides:
        try:
            settings = settings.replace(**options.controller_overrides)
        except (TypeError, ValueError) as error:
            raise controller_parameter_error('controller_overrides',
                                             options.controller_overrides, error, namespace)
    try:
        settings.validate()
    except ValueError as error:
        raise controller_parameter_error('controller_overrides' if options.controller_overrides
                                         else 'controller', options.controller_overrides or
                                         options.controller, error, namespace)
    return settings, scenario


class MpcDcbfNode:
    def __init__(self, controller, options, scenario=None, goal_tolerance_m=None):
        self.controller = controller
        self.settings = controller.settings
        self.options = options            # MpcDcbfSettings
        self.frame_id = options.frame_id
        self.lock = threading.RLock()
        self.odometry = None          # (stamp, state (3,))
        self.robot_covariance = (0.0, 0.0, 0.0, 0.0)   # x, y block of the odometry covariance
        self.yaw_std = 0.0            # [rad] from the odometry covariance
        self.robot_inflation_m = 0.0  # added to every obstacle radius for the robot's uncertainty
        self.obstacles_msg = None
        self.obstacles_received = None
        self.mission_start = None     # ROS time the reference's t = 0 refers to
        self.reference = None
        self.reference_label = ''
        self.mode = ControllerStatus.MODE_IDLE
        self.rejection = ''           # why the last goal was refused (mode STOPPED, holding)
        self.operator_stopped = False
        self.hold_pose = None         # set-point while holding (None while tracking)
        self.stop_reason = ''         # reason of the current stop ('' while the controller runs)
        self.paused_since = None      # ROS time a trajectory stopped being tracked
        self.goal_reported = False
        self.goal_tolerance_m = goal_tolerance_m or options.goal_tolerance_m
        self.goal_tolerance_rad = options.goal_tolerance_rad
        self.counts = dict(steps=0, holds=0, fallbacks=0, failures=0, stale_stops=0,
                           rejected_goals=0, errors=0, acquisition_steps=0, replans=0)
        self.path_goal = None         # goal pose the path layer plans to (None: no path layer)
        self.path_layer = None        # the PathLayer of that goal
        self.acquisition = HeadingAcquisition(AcquisitionSettings(
            speed_m_s=options.heading_acquisition_speed_m_s,
            distance_m=options.heading_acquisition_distance_m,
            attempts=options.heading_acquisition_attempts))
        self.last_result = None
        self.last_status = None
        self.diagnosis = (DiagnosticStatus.WARN, 'starting', '')   # level, message, safety

        self.pub_cmd = rospy.Publisher('/cmd_vel', Twist, queue_size=2)
        self.pub_predicted = rospy.Publisher('~predicted_path', Path, queue_size=2)
        self.pub_reference = rospy.Publisher('~reference_path', Path, queue_size=1, latch=True)
        self.pub_status = rospy.Publisher('~status', ControllerStatus, queue_size=5)
        self.pub_markers = rospy.Publisher('~markers', MarkerArray, queue_size=2)
        rate_hz = options.control_rate_hz or 1.0 / self.settings.Ts
        self.updater = make_updater('mecanum_robot')
        self.updater.add('controller', self.diagnose)
        self.cmd_rate = {'min': 0.9 * rate_hz, 'max': 1.1 * rate_hz}
        self.cmd_diagnostic = HeaderlessTopicDiagnostic(
            '/cmd_vel', self.updater, FrequencyStatusParam(self.cmd_rate, 0.0, 10))
        rospy.Subscriber('/robot/odometry', Odometry, self.on_odometry, queue_size=2)
        rospy.Subscriber('/obstacles', ObstacleArray, self.on_obstacles, queue_size=2)
        rospy.Subscriber('/move_base_simple/goal', PoseStamped, self.on_goal, queue_size=2)
        rospy.Subscriber('~path', Path, self.on_path, queue_size=1)
        rospy.Subscriber('~stop', Bool, self.on_stop, queue_size=1)
        if options.wait_for_mission_start:
            rospy.Subscriber('/mission/start', Time, self.on_mission_start, queue_size=1)

        if scenario is not None:
            self.set_reference(scenario.reference(), 'scenario %s' % scenario.name,
                               start_now=False)
            if scenario.uses_planner:
                self.path_layer = PathLayer.for_controller(scenario.planner, self.settings)
                self.path_goal = np.asarray(scenario.reference().final_pose(), dtype=float)
        if self.path_layer is None and options.path_layer_settings.enabled:
            # goals clicked in RViz (also over a scenario that runs without the path layer)
            self.path_layer = PathLayer.for_controller(options.path_layer_settings,
                                                       self.settings)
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
        state = np.array([p.x, p.y, yaw_of(msg.pose.pose.orientation)])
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
        yaw_variance = c[YAW_VARIANCE_INDEX]
        # a NaN variance is no confidence at all
        yaw_std = math.sqrt(yaw_variance) if yaw_variance >= 0.0 else math.inf
        with self.lock:
            self.odometry = (rospy.Time.now(), state)
            self.robot_covariance = (c[0], c[1], c[6], c[7])
            self.yaw_std = yaw_std if math.isfinite(yaw_std) else math.inf

    def on_obstacles(self, msg):
        with self.lock:
            self.obstacles_msg = msg
            self.obstacles_received = rospy.Time.now()

    def on_mission_start(self, msg):
        with self.lock:
            if self.mission_start is None:
                self.mission_start = msg.data
                rospy.loginfo('%s: mission starts at t = %.2f s', NODE, msg.data.to_sec())

    def on_stop(self, msg):
        with self.lock:
            if bool(msg.data) != self.operator_stopped:
                self.operator_stopped = bool(msg.data)
                if self.operator_stopped:
                    rospy.logwarn('%s: operator stop: zero command until ~stop is false', NODE)
                else:
                    rospy.loginfo('%s: operator stop released, resuming', NODE)

    def on_goal(self, msg):
        p = msg.pose.position
        goal = np.array([p.x, p.y, yaw_of(msg.pose.orientation)])
        reason = self.goal_problem(msg.header.frame_id, goal)
        with self.lock:
            if reason:
                self.reject_goal(reason, goal)
                return
            rospy.loginfo('%s: new goal (%.2f, %.2f, %.2f rad)', NODE, *goal)
            self.acquisition.reset()   # a new goal gets new heading-acquisition attempts
            if self.settings.homotopy_candidates != self.options.goal_homotopy_candidates:
                # a clicked goal gets the candidates (no rebuild: not a structural setting)
                self.controller.update_settings(
                    homotopy_candidates=self.options.goal_homotopy_candidates)
                self.settings = self.controller.settings
            if self.path_layer is not None:
                self.path_layer.reset()
                self.path_goal = goal
                # planned on the next control step, from the robot's pose then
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
        reference = PathReference.waypoints(np.array(points), self.options.path_speed_m_s,
                                            heading=heading)
        with self.lock:
            self.path_goal = None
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

    def reject_goal(self, reason, goal):
        self.counts['rejected_goals'] += 1
        self.reference = None
        self.path_goal = None
        self.mode = ControllerStatus.MODE_STOPPED
        self.rejection = 'goal rejected: %s' % reason
        rospy.logerr('%s: rejected goal (%.2f, %.2f, %.2f rad): %s. Holding position.',
                     NODE, goal[0], goal[1], goal[2], reason)

    def set_reference(self, reference, label, start_now):
        self.reference = reference
        self.reference_label = label
        self.goal_reported = False
        self.rejection = ''
        self.hold_pose = None
        self.paused_since = None
        self.controller.reset()
        if start_now or not self.options.wait_for_mission_start:
            self.mission_start = None if not start_now else rospy.Time.now()
        self.mode = ControllerStatus.MODE_SETPOINT if math.isinf(reference.duration()) \
            else ControllerStatus.MODE_TRAJECTORY
        self.publish_reference_path(reference)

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

    def obstacles_age(self, now):
        return math.inf if self.obstacles_received is None else \
            (now - self.obstacles_received).to_sec()

    def current_obstacles(self, now):
        """ObstacleStates extrapolated to ``now`` at constant velocity (at most over the timeout
        and the grace); radius = the tracker's effective radius plus the robot's own position
        uncertainty (robot_uncertainty_sigmas); velocity_std from the velocity covariance (the
        controller grows the radius with it over the horizon)."""
        msg = self.obstacles_msg
        if msg is None:
            return []
        horizon = self.options.obstacles_timeout_s + self.options.obstacles_grace_s
        dt = min(max((now - msg.header.stamp).to_sec(), 0.0), horizon)
        result = []
        for o in msg.obstacles:
            values = (o.position.x, o.position.y, o.velocity.x, o.velocity.y, o.effective_radius)
            if not all(math.isfinite(v) for v in values) or o.effective_radius < 0:
                self.counts['errors'] += 1
                rospy.logwarn_throttle(5.0, '%s: ignoring malformed obstacle %d' % (NODE, o.id))
                continue
            velocity_std = 0.0 if o.is_static else worst_axis_std(o.velocity_covariance)
            if not math.isfinite(velocity_std):
                self.counts['errors'] += 1
                rospy.logwarn_throttle(5.0, '%s: obstacle %d has a malformed velocity covariance; '
                                       'using its position only' % (NODE, o.id))
                velocity_std = 0.0
            result.append(ObstacleState(
                x=o.position.x + o.velocity.x * dt, y=o.position.y + o.velocity.y * dt,
                vx=o.velocity.x, vy=o.velocity.y,
                radius=max(o.effective_radius, o.radius) + self.robot_inflation_m,
                id=int(o.id), is_static=bool(o.is_static), velocity_std=velocity_std))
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

    def stop_needed(self, now):
        """Why the controller cannot run at all ('' when it can): unknown pose, operator stop,
        obstacles unknown beyond the grace."""
        if self.odometry is None:
            return 'no /robot/odometry received yet'
        age = (now - self.odometry[0]).to_sec()
        if age > self.options.odometry_timeout_s:
            return "%s /robot/odometry for %.1f s" % (STALE_PREFIX, age)
        if self.operator_stopped:
            return OPERATOR_STOP
        if self.options.require_obstacles:
            if self.obstacles_received is None:
                return 'no /obstacles received yet'
            age = self.obstacles_age(now)
            if age > self.options.obstacles_timeout_s + self.options.obstacles_grace_s:
                return "%s /obstacles for %.1f s" % (STALE_PREFIX, age)
        return ''

    def hold_needed(self, now, state):
        """Why the robot holds a set-point instead of tracking ('' when it tracks)."""
        if self.options.require_obstacles:
            age = self.obstacles_age(now)
            if age > self.options.obstacles_timeout_s:
                return "%s /obstacles for %.1f s: holding with the last obstacles" % (
                    STALE_PREFIX, age)
        if self.mode == ControllerStatus.MODE_STOPPED and self.rejection:
            return self.rejection
        if self.reference is None:
            return 'no goal'
        if self.mode == ControllerStatus.MODE_GOAL_REACHED:
            return 'goal reached'
        if self.yaw_std > self.options.max_yaw_std_rad:
            return '%s (yaw std %.2f rad > %.2f rad)' % (HEADING_UNCERTAIN, self.yaw_std,
                                                         self.options.max_yaw_std_rad)
        if self.options.wait_for_mission_start and self.mission_start is None:
            return 'waiting for /mission/start'
        return ''

    def on_timer(self, _event):
        now = rospy.Time.now()
        try:
            with self.lock:
                self.control_step(now)
        except Exception as error:   # never die with the wheels turning: stop and report
            self.counts['errors'] += 1
            rospy.logerr_throttle(2.0, '%s: control step failed: %r; commanding zero' %
                                  (NODE, error))
            with self.lock:
                self.stop(now, 'control step failed: %r' % (error,))

    def control_step(self, now):
        reason = self.stop_needed(now)
        if reason:
            self.stop(now, reason)
            return
        if self.stop_reason:
            rospy.loginfo('%s: %s is over, resuming', NODE, self.stop_reason)
            self.stop_reason = ''
            self.controller.reset()
        state = self.odometry[1]
        self.robot_inflation_m = inflation(self.robot_covariance,
                                           self.options.robot_uncertainty_sigmas,
                                           self.options.max_robot_inflation_m)
        obstacles = self.current_obstacles(now)
        reason = self.hold_needed(now, state)
        if not reason.startswith(HEADING_UNCERTAIN):
            self.acquisition.reset()
        elif self.options.heading_acquisition and self.mode in (
                ControllerStatus.MODE_SETPOINT, ControllerStatus.MODE_TRAJECTORY,
                ControllerStatus.MODE_STALLED):
            u = self.acquisition.command(now.to_sec(), state, obstacles,
                                         self.settings.robot_radius, self.settings.d_safe,
                                         self.settings.arena)
            if u is not None:
                self.acquire_heading(now, state, obstacles, u, reason)
                return
            reason = '%s; %s' % (reason, self.acquisition.reason)
        if reason:
            self.hold(now, state, obstacles, reason)
        else:
            self.track(now, state, obstacles)

    def acquire_heading(self, now, state, obstacles, u, reason):
        """A heading-acquisition move: straight ahead in the body frame, without the controller
        (whose barrier would use the unknown heading); heading_acquisition.disc_is_clear checked
        that every pose the move can reach is outside every safety circle."""
        self.pause_trajectory(now)
        self.hold_pose = None   # a hold after the move holds where the move ended
        self.counts['acquisition_steps'] += 1
        cmd = Twist()
        cmd.linear.x, cmd.linear.y, cmd.angular.z = u
        self.publish_step(now, state, obstacles, None, None, cmd, self.mode,
                          '%s: %s' % (reason, self.acquisition.reason), DiagnosticStatus.WARN)

    def pause_trajectory(self, now):
        if self.paused_since is None and self.mission_start is not None and \
                self.mode == ControllerStatus.MODE_TRAJECTORY:
            self.paused_since = now

    def resume_trajectory(self, now):
        # A trajectory's clock pauses while the robot is not tracking it: it resumes where it
        # stopped instead of chasing a reference that ran on (and cutting corners to catch up).
        if self.paused_since is not None and self.mission_start is not None:
            self.mission_start += now - self.paused_since
        self.paused_since = None

    def stop(self, now, reason):
        """Zero command without the controller (pose unknown, obstacles unknown, operator)."""
        if reason != self.stop_reason:
            if reason.startswith(STALE_PREFIX):
                self.counts['stale_stops'] += 1
            self.stop_reason = reason
        if reason.startswith(STALE_PREFIX):
            rospy.logerr_throttle(2.0, '%s: %s. Stopping robot until it continues.'
                                  % (NODE, reason))
        elif reason.startswith('no '):   # start-up: not an error yet
            rospy.logwarn_throttle(10.0, '%s: waiting for inputs (%s); commanding zero'
                                   % (NODE, reason))
        self.pause_trajectory(now)
        self.hold_pose = None
        state = self.odometry[1] if self.odometry is not None else None
        level = DiagnosticStatus.ERROR if reason.startswith(STALE_PREFIX) or \
            reason.startswith('control step failed') else DiagnosticStatus.WARN
        self.publish_step(now, state, [], None, None, Twist(), ControllerStatus.MODE_STOPPED,
                          reason, level)

    def hold_setpoint(self, state):
        """The pose held: the goal once reached, else the pose where the hold began. Within the
        goal tolerance of it the set-point is the current pose, so the robot does not chase
        localisation noise and only the barrier moves it."""
        if self.mode == ControllerStatus.MODE_GOAL_REACHED and self.reference is not None:
            target = np.asarray(self.reference.final_pose(), dtype=float)
        else:
            if self.hold_pose is None:
                self.hold_pose = np.array(state, dtype=float)
            target = self.hold_pose
        near = math.hypot(state[0] - target[0], state[1] - target[1]) <= \
            self.goal_tolerance_m and \
            abs(angle_difference(state[2], target[2])) <= self.goal_tolerance_rad
        return np.array(state, dtype=float) if near else target

    def hold(self, now, state, obstacles, reason):
        """Hold a set-point with the D-CBF constraints active (see hold_setpoint)."""
        self.pause_trajectory(now)
        # With an uncertain heading the robot never drives back to an earlier pose: every body
        # command would go in an unknown direction; it holds where it is, barrier active.
        setpoint = np.array(state, dtype=float) if reason.startswith(HEADING_UNCERTAIN) \
            else self.hold_setpoint(state)
        x_ref = np.tile(setpoint, (self.settings.N + 1, 1))
        result = self.controller.step(state, x_ref, obstacles)
        self.counts['holds'] += 1
        mode = self.mode if self.reference is not None or self.rejection else \
            ControllerStatus.MODE_IDLE
        level = DiagnosticStatus.OK
        if reason.startswith(STALE_PREFIX) or reason.startswith(HEADING_UNCERTAIN) or \
                self.rejection:
            level = DiagnosticStatus.WARN
        self.publish_step(now, state, obstacles, result, x_ref, self.command(result), mode,
                          reason, level)

    def track(self, now, state, obstacles):
        self.hold_pose = None
        if self.mission_start is None:
            self.mission_start = now
        self.resume_trajectory(now)
        t = (now - self.mission_start).to_sec()
        s = self.settings
        if self.path_goal is not None and not self.follow_path_layer(max(t, 0.0), state,
                                                                     obstacles):
            self.hold(now, state, obstacles, self.rejection)
            return
        x_ref = self.reference.sample(max(t, 0.0), s.Ts, s.N + 1)
        result = self.controller.step(state, x_ref, obstacles)
        self.counts['steps'] += 1
        final = self.reference.final_pose()
        finished = math.isinf(self.reference.duration()) or self.reference.is_finished(t)
        if finished and math.hypot(state[0] - final[0], state[1] - final[1]) <= \
                self.goal_tolerance_m and \
                abs(angle_difference(state[2], final[2])) <= self.goal_tolerance_rad:
            self.mode = ControllerStatus.MODE_GOAL_REACHED
            if not self.goal_reported:
                self.goal_reported = True
                rospy.loginfo('%s: goal reached (%s) at (%.3f, %.3f, %.3f rad) after %.1f s; '
                              'holding it with the barrier active', NODE, self.reference_label,
                              state[0], state[1], state[2], t)
        reason, level = '', DiagnosticStatus.OK
        if self.path_layer is not None and self.path_goal is not None and \
                self.path_layer.status.state == STATE_STALLED and \
                self.mode != ControllerStatus.MODE_GOAL_REACHED:
            self.mode = ControllerStatus.MODE_STALLED
            reason, level = 'stalled: %s' % self.path_layer.status.reason, DiagnosticStatus.WARN
        elif self.mode == ControllerStatus.MODE_STALLED:
            self.mode = ControllerStatus.MODE_SETPOINT   # progress again (path-layer goals)
        self.publish_step(now, state, obstacles, result, x_ref, self.command(result), self.mode,
                          reason, level)

    def follow_path_layer(self, t, state, obstacles):
        """Update the path layer for this step; the reference becomes its path. False (and the
        goal refused) when it finds no collision-free path."""
        statics = [o for o in obstacles if o.is_static]
        movers = [o for o in obstacles if not o.is_static]
        replans = self.path_layer.status.replans
        reference = self.path_layer.update(t, state, statics, self.path_goal, movers)
        if reference is None:
            self.reject_goal(self.path_layer.status.reason or 'no collision-free path',
                             self.path_goal)
            return False
        if self.path_layer.status.replans != replans:
            self.counts['replans'] += 1
            rospy.loginfo('%s: path layer planned (%s): %.2f m to the goal', NODE,
                          self.path_layer.status.last_replan_reason,
                          self.path_layer.status.remaining_m)
            self.publish_reference_path(reference, t)
        # The mode stays MODE_SETPOINT: the robot drives to a goal pose, along a planned path.
        self.reference = reference
        return True

    def command(self, result):
        """The Twist of a step's first input (zero if the controller returned none)."""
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
        return cmd

    # -- outputs ---------------------------------------------------------------------------------

    def publish_step(self, now, state, obstacles, result, x_ref, cmd, mode, reason, level):
        """The one output path of every control step: command, status, path, markers and
        diagnostics. ``reason``: why the robot holds or stops ('' while tracking)."""
        self.pub_cmd.publish(cmd)
        self.cmd_diagnostic.tick()
        self.last_result = result
        safety = str(getattr(result, 'safety', 'none')) if result is not None else 'none'
        if result is not None:
            self.pub_predicted.publish(path_msg(self.frame_id, now, result.X))
            level = max(level, SAFETY_LEVELS.get(safety, DiagnosticStatus.WARN))
        status = self.status_msg(now, state, obstacles, result, x_ref, mode, reason, safety)
        self.pub_status.publish(status)
        self.last_status = status
        self.publish_markers(now, state, result, obstacles, status, reason)
        if result is not None and not result.success:
            message = 'solver fallback: %s' % result.status
        elif safety not in ('none', 'slack-later'):
            message = 'safety: %s' % safety
        else:
            message = ''
        message = '; '.join(m for m in (reason, message) if m) or 'ok'
        changed = level != self.diagnosis[0]
        self.diagnosis = (level, message, safety)
        if changed:   # a change of level is news: do not wait for the period
            self.updater.force_update()
        else:
            self.updater.update()

    def distance_to_goal(self, state, x_ref, mode):
        if state is None or self.reference is None:
            return float('nan')
        target = x_ref[0] if x_ref is not None and mode == ControllerStatus.MODE_TRAJECTORY \
            else self.reference.final_pose()
        return math.hypot(state[0] - target[0], state[1] - target[1])

    def status_msg(self, now, state, obstacles, result, x_ref, mode, reason, safety):
        msg = ControllerStatus()
        msg.header.stamp = now
        msg.header.frame_id = self.frame_id
        msg.mode = mode
        msg.mode_name = MODE_NAMES[mode]
        msg.controller = self.settings.controller
        msg.solver = self.settings.solver
        msg.num_obstacles = len(obstacles)
        msg.distance_to_goal = self.distance_to_goal(state, x_ref, mode)
        msg.safety = safety
        if result is None:
            msg.success = False
            msg.solver_status = reason or 'not solving'
            msg.min_barrier = float('inf')
        else:
            msg.success = bool(result.success)
            msg.solver_status = '%s (holding, barrier active; solver: %s)' % (
                reason, result.status) if reason else str(result.status)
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
        values = dict(mode=MODE_NAMES[self.last_status.mode] if self.last_status else 'starting',
                      safety=safety, controller=s.controller, solver=s.solver, gamma=s.gamma,
                      d_safe_m=s.d_safe, v_max_m_s=s.v_max, omega_max_rad_s=s.omega_max,
                      yaw_std_rad='%.3f' % self.yaw_std, operator_stop=self.operator_stopped)
        values.update(self.counts)
        for key, value in values.items():
            stat.add(key, str(value))
        return stat

    def publish_markers(self, now, state, result, obstacles, status, reason):
        if not self.options.publish_markers or self.pub_markers.get_num_connections() == 0:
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
                        self.options.prediction_marker_every):
                    out.append(marker_msgs.disc(
                        markers.NS_PREDICTED_OBSTACLES, obstacle.id * 1000 + k, x, y,
                        obstacle.radius, markers.COLOURS['prediction'], frame, now, lifetime,
                        height=0.01, alpha=markers.fade_alpha(k, s.N)))
        if result is not None and result.candidates:
            drawn = [c for c in result.candidates if c[1] is not None]
            for index, ((label, colour, width), candidate) in enumerate(zip(
                    markers.candidate_styles(result.candidates, result.topology), drawn)):
                out.append(marker_msgs.line_strip(
                    markers.NS_CANDIDATES, index, [(p[0], p[1]) for p in candidate[1]],
                    markers.COLOURS[colour], width, frame, now, lifetime, z=0.04))
        if self.reference is not None:
            goal = self.reference.final_pose()
            arrow = marker_msgs.base_marker(markers.NS_GOAL, 0, Marker.ARROW, frame, now,
                                            lifetime)
            arrow.pose = pose_stamped(frame, now, *goal).pose
            arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.25, 0.04, 0.04
            arrow.color = marker_msgs.colour(markers.COLOURS['goal'])
            out.append(arrow)
        if state is not None:
            note = None
            if reason:
                note = ('stop: %s' if result is None else 'hold: %s') % reason
            content = markers.status_text(
                status.mode_name, status.min_barrier, status.solve_time, status.success or
                result is None, status.solver_status if status.fallback_used else None,
                status.num_active_constraints, status.num_obstacles, status.distance_to_goal,
                safety=status.safety, note=note)
            out.append(marker_msgs.text(markers.NS_STATUS_TEXT, 0, state[0], state[1] + 0.45,
                                        0.3, content, frame, now, lifetime))
        self.pub_markers.publish(MarkerArray(markers=out))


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
    goal_tolerance_m = None
    if scenario is not None and 'goal_tolerance_m' not in private_parameters():
        # a scenario's own tolerance when larger, unless ~goal_tolerance_m is set explicitly
        goal_tolerance_m = max(scenario.goal_tolerance_m, options.goal_tolerance_m)
    controller = MpcController(settings)   # builds the CasADi problem once
    node = MpcDcbfNode(controller, options, scenario, goal_tolerance_m)
    if options.dynamic_reconfigure:
        node.reconfigure = start_reconfigure(node)
    rospy.spin()
