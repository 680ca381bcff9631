"""obstacle_tracker node: static obstacles (parameters or scenario) + moving obstacles tracked from
/hedgehogs/odometry -> /obstacles (mecanum_nav/ObstacleArray) at a fixed rate, its markers and
/diagnostics. The tracking rules live in the ROS-free ``obstacle_tracker`` module."""
import collections
import math
import re

import rospy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point, Vector3
from nav_msgs.msg import Odometry
from visualization_msgs.msg import MarkerArray

from marvelmind_nav.msg import hedge_pos_ang

from mecanum_nav.ros import marker_msgs, node_util
from mecanum_nav import markers
from mecanum_nav.msg import Obstacle, ObstacleArray
from mecanum_nav.obstacle_tracker import (ObstacleTracker, TrackedObstacle, TrackerConfig,
                                          parse_radius_by_address, parse_static_obstacles)

NODE = 'obstacle_tracker'
HEDGEHOG_FRAME = re.compile(r'^hedgehog_(\d+)$')


def scenario_obstacles(name_or_path):
    """(static obstacles, {address: radius}) of a scenario file (SIM's loader)."""
    from mecanum_nav.scenario import load_scenario
    scenario = load_scenario(name_or_path)
    static = [TrackedObstacle(id=int(o.id) if getattr(o, 'id', 0) else 1000 + i, x=float(o.x),
                              y=float(o.y), radius=float(o.radius),
                              effective_radius=float(o.radius), is_static=True)
              for i, o in enumerate(scenario.static_obstacles)]
    radii = {int(m.address): float(m.radius) for m in scenario.moving_obstacles}
    return static, radii


def read_config():
    """All parameters, validated; raises node_util.ParameterError / ValueError."""
    p = node_util.param
    scenario = p('scenario', '', str)
    static = parse_static_obstacles(p('static_obstacles', [], list, accepted='of {x, y, radius}'))
    radii = parse_radius_by_address(
        p('obstacle_addresses', [], list, accepted='of hedgehog addresses 1..254'),
        p('obstacle_radii_m', [], list, accepted='of radii in m'),
        p('obstacle_radius_default_m', 0.10, float, lambda v: v > 0, '> 0 m'))
    if scenario:
        try:
            scenario_static, scenario_radii = scenario_obstacles(scenario)
        except (OSError, ValueError, KeyError) as error:
            raise node_util.ParameterError('parameter %s = %r: cannot load scenario: %s'
                                           % (rospy.resolve_name('~scenario'), scenario, error))
        static = static + scenario_static
        for address, radius in scenario_radii.items():
            radii.setdefault(address, radius)
    config = TrackerConfig(
        static_obstacles=static, radius_by_address=radii,
        track_timeout_s=p('track_timeout_s', 1.0, float, lambda v: v > 0, '> 0 s'),
        inflation_sigmas=p('inflation_sigmas', 2.0, float, lambda v: v >= 0, '>= 0'),
        max_inflation_m=p('max_inflation_m', 0.10, float, lambda v: v >= 0, '>= 0 m'),
        robot_radius_m=p('robot_radius_m', 0.235, float, lambda v: v >= 0, '>= 0 m'),
        reach_m=p('reach_m', 0.0, float, lambda v: v >= 0, '>= 0 m (0 disables)'),
        reach_horizon_s=p('reach_horizon_s', 2.0, float, lambda v: v >= 0, '>= 0 s'),
        max_obstacles=p('max_obstacles', 0, int, lambda v: v >= 0, '>= 0 (0 = no limit)'))
    config.validate()
    options = dict(
        rate_hz=p('publish_rate_hz', 10.0, float, lambda v: 0 < v <= 200, 'in (0, 200] Hz'),
        frame_id=p('frame_id', 'map', str, lambda v: bool(v), 'non-empty'),
        use_robot_position=p('use_robot_position', True, bool),
        robot_timeout_s=p('robot_timeout_s', 0.5, float, lambda v: v > 0, '> 0 s'),
        show_raw_fixes=p('show_raw_fixes', True, bool),
        raw_fix_window_s=p('raw_fix_window_s', 2.0, float, lambda v: v > 0, '> 0 s'),
        robot_address=p('robot_address', 5, int, lambda v: 0 < v < 255, '1..254'))
    return config, options


class ObstacleTrackerNode:
    def __init__(self, config, options):
        self.tracker = ObstacleTracker(config)
        self.frame_id = options['frame_id']
        self.use_robot_position = options['use_robot_position']
        self.robot_timeout_s = options['robot_timeout_s']
        self.period_s = 1.0 / options['rate_hz']
        self.robot_xy = None
        self.robot_stamp = None
        self.refused_frame = 0
        self.pub_obstacles = rospy.Publisher('/obstacles', ObstacleArray, queue_size=2)
        self.pub_markers = rospy.Publisher('~markers', MarkerArray, queue_size=2)
        self.pub_diagnostics = rospy.Publisher('/diagnostics', DiagnosticArray, queue_size=5)
        rospy.Subscriber('/hedgehogs/odometry', Odometry, self.on_hedgehog, queue_size=20)
        rospy.Subscriber('/robot/odometry', Odometry, self.on_robot, queue_size=2)
        self.last_diagnostics = rospy.Time(0)
        self.robot_address = options['robot_address']
        self.raw_fix_window_s = options['raw_fix_window_s']
        self.raw_fixes = collections.defaultdict(collections.deque)   # address -> (t, x, y)
        if options['show_raw_fixes']:
            # Raw fixes are only drawn (never tracked): they show what the beacons report.
            rospy.Subscriber('hedge_pos_ang', hedge_pos_ang, self.on_raw_fix, queue_size=20)
        rospy.loginfo('%s: %d static obstacles, tracking hedgehogs %s, publishing /obstacles at '
                      '%.1f Hz', NODE, len(config.static_obstacles), self.tracker.addresses,
                      options['rate_hz'])
        self.timer = node_util.guarded_timer(self.period_s, self.timer_step, NODE)

    def on_robot(self, msg):
        p = msg.pose.pose.position
        if math.isfinite(p.x) and math.isfinite(p.y):
            self.robot_xy = (p.x, p.y)
            self.robot_stamp = rospy.Time.now()

    def on_hedgehog(self, msg):
        match = HEDGEHOG_FRAME.match(msg.child_frame_id)
        if match is None:
            self.tracker.rejected += 1
            rospy.logwarn_throttle(5.0, '%s: ignoring /hedgehogs/odometry with child_frame_id %r '
                                   '(expected hedgehog_<address>)' % (NODE, msg.child_frame_id))
            return
        if msg.header.frame_id and msg.header.frame_id.lstrip('/') != self.frame_id:
            self.refused_frame += 1
            rospy.logwarn_throttle(5.0, '%s: ignoring hedgehog estimate in frame %r (expected %r)'
                                   % (NODE, msg.header.frame_id, self.frame_id))
            return
        address = int(match.group(1))
        stamp = msg.header.stamp if not msg.header.stamp.is_zero() else rospy.Time.now()
        c = msg.pose.covariance
        p = msg.pose.pose.position
        v = msg.twist.twist.linear
        accepted = self.tracker.update(address, stamp.to_sec(), p.x, p.y, v.x, v.y,
                                       (c[0], c[1], c[6], c[7]))
        if not accepted and address in self.tracker.config.radius_by_address:
            rospy.logwarn_throttle(5.0, '%s: refused estimate of hedgehog %d (non-finite or out '
                                   'of order), %d refused so far'
                                   % (NODE, address, self.tracker.rejected))

    def on_raw_fix(self, msg):
        if markers.usable_fix(msg.x_m, msg.y_m, msg.flags):
            self.raw_fixes[int(msg.address)].append((rospy.Time.now().to_sec(), msg.x_m, msg.y_m))

    def recent_fixes(self, now_s):
        result = {}
        for address, fixes in self.raw_fixes.items():
            while fixes and (now_s - fixes[0][0] > self.raw_fix_window_s or fixes[0][0] > now_s):
                fixes.popleft()
            result[address] = [(x, y) for _, x, y in fixes]
        return result

    def timer_step(self, _event):
        now = rospy.Time.now()
        robot_xy = None
        if self.use_robot_position and self.robot_stamp is not None and \
                (now - self.robot_stamp).to_sec() <= self.robot_timeout_s:
            robot_xy = self.robot_xy
        obstacles = self.tracker.obstacles(now.to_sec(), robot_xy)
        array = ObstacleArray()
        array.header.stamp = now
        array.header.frame_id = self.frame_id
        for o in obstacles:
            array.obstacles.append(Obstacle(
                id=o.id, position=Point(x=o.x, y=o.y, z=0.0),
                velocity=Vector3(x=o.vx, y=o.vy, z=0.0), radius=o.radius,
                effective_radius=o.effective_radius, position_covariance=list(o.covariance),
                is_static=o.is_static))
        self.pub_obstacles.publish(array)
        if self.pub_markers.get_num_connections() > 0:
            lifetime_s = 3.0 * self.period_s
            array_markers = marker_msgs.obstacle_markers(obstacles, self.frame_id, now,
                                                         lifetime_s)
            array_markers += marker_msgs.fix_markers(self.recent_fixes(now.to_sec()),
                                                     self.robot_address, self.frame_id, now,
                                                     lifetime_s)
            self.pub_markers.publish(MarkerArray(markers=array_markers))
        if (now - self.last_diagnostics).to_sec() >= 1.0 or now < self.last_diagnostics:
            self.last_diagnostics = now
            self.publish_diagnostics(now, obstacles)

    def publish_diagnostics(self, now, obstacles):
        ages = self.tracker.track_ages(now.to_sec())
        missing = [a for a in self.tracker.addresses if a not in ages]
        if missing:
            level, message = node_util.WARN, 'no track of hedgehog(s) %s' % missing
        else:
            level, message = node_util.OK, '%d obstacles' % len(obstacles)
        node_util.publish_diagnostics(self.pub_diagnostics, [node_util.diagnostic(
            '%s: obstacles' % NODE, level, message, hardware_id='marvelmind',
            published=len(obstacles), left_out=self.tracker.left_out,
            tracks=','.join('%d:%.2fs' % (a, ages[a]) for a in sorted(ages)),
            refused_estimates=self.tracker.rejected + self.refused_frame,
            stale_drops=self.tracker.stale_drops)], now)


def main():
    rospy.init_node(NODE)
    try:
        config, options = read_config()
    except ValueError as error:
        node_util.exit_on_parameter_error(NODE, error)
    ObstacleTrackerNode(config, options)
    rospy.spin()
