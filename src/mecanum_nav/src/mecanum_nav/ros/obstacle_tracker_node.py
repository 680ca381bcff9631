"""obstacle_tracker node: static obstacles (parameters or scenario) + moving obstacles tracked from
/hedgehogs/odometry -> /obstacles (mecanum_nav/ObstacleArray) at a fixed rate, its markers and
/diagnostics. The tracking rules live in the ROS-free ``obstacle_tracker`` module."""
import collections
import math
import re

import rospy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Point, Vector3
from nav_msgs.msg import Odometry
from visualization_msgs.msg import MarkerArray

from marvelmind_nav.msg import hedge_pos_ang

from mecanum_common.ros.node import guarded_timer, make_updater, or_exit, read_settings

from mecanum_nav.ros import marker_msgs
from mecanum_nav import markers
from mecanum_nav.msg import Obstacle, ObstacleArray
from mecanum_nav.obstacle_tracker import ObstacleTracker, ObstacleTrackerSettings, scenario_obstacles

NODE = 'obstacle_tracker'
HEDGEHOG_FRAME = re.compile(r'^hedgehog_(\d+)$')


def read_config():
    """(TrackerConfig, settings) from the private parameters, read once; a bad value or an
    unloadable scenario ends the node with exit code 2 and the parameter's name and value."""
    settings = read_settings(ObstacleTrackerSettings)
    static, radii = [], {}
    if settings.scenario:
        from mecanum_nav.scenario import scenario_parameter
        static, radii = scenario_obstacles(
            or_exit(scenario_parameter, settings.scenario, rospy.get_name() + '/'))
    return settings.tracker_config(static, radii), settings


class ObstacleTrackerNode:
    def __init__(self, config, settings):
        self.tracker = ObstacleTracker(config)
        self.frame_id = settings.frame_id
        self.use_robot_position = settings.use_robot_position
        self.robot_timeout_s = settings.robot_timeout_s
        self.period_s = 1.0 / settings.publish_rate_hz
        self.robot_xy = None
        self.robot_stamp = None
        self.refused_frame = 0
        self.pub_obstacles = rospy.Publisher('obstacles', ObstacleArray, queue_size=2)
        self.pub_markers = rospy.Publisher('~markers', MarkerArray, queue_size=2)
        self.updater = make_updater('marvelmind')
        self.updater.add('obstacles', self.diagnose)
        self.obstacles_now = []
        rospy.Subscriber('hedgehogs/odometry', Odometry, self.on_hedgehog, queue_size=20)
        rospy.Subscriber('robot/odometry', Odometry, self.on_robot, queue_size=2)
        self.robot_address = settings.robot_address
        self.raw_fix_window_s = settings.raw_fix_window_s
        self.raw_fixes = collections.defaultdict(collections.deque)   # address -> (t, x, y)
        if settings.show_raw_fixes:
            # Raw fixes are only drawn (never tracked): they show what the beacons report.
            rospy.Subscriber('hedge_pos_ang', hedge_pos_ang, self.on_raw_fix, queue_size=20)
        rospy.loginfo('%s: %d static obstacles, tracking hedgehogs %s, publishing /obstacles at '
                      '%.1f Hz', NODE, len(config.static_obstacles), self.tracker.addresses,
                      settings.publish_rate_hz)
        self.timer = guarded_timer(self.period_s, self.timer_step, NODE)
        self.diagnostics_timer = guarded_timer(1.0, lambda _e: self.updater.force_update(), NODE)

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
        cv = msg.twist.covariance
        p = msg.pose.pose.position
        v = msg.twist.twist.linear
        accepted = self.tracker.update(address, stamp.to_sec(), p.x, p.y, v.x, v.y,
                                       (c[0], c[1], c[6], c[7]), (cv[0], cv[1], cv[6], cv[7]))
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
                velocity_covariance=list(o.velocity_covariance), is_static=o.is_static,
                last_fix=now if o.is_static else rospy.Time.from_sec(o.stamp)))
        array.never_reported = self.tracker.never_reported()
        self.pub_obstacles.publish(array)
        if self.pub_markers.get_num_connections() > 0:
            lifetime_s = 3.0 * self.period_s
            array_markers = marker_msgs.obstacle_markers(obstacles, self.frame_id, now,
                                                         lifetime_s)
            array_markers += marker_msgs.fix_markers(self.recent_fixes(now.to_sec()),
                                                     self.robot_address, self.frame_id, now,
                                                     lifetime_s)
            self.pub_markers.publish(MarkerArray(markers=array_markers))
        self.obstacles_now = obstacles

    def diagnose(self, status):
        now = rospy.Time.now().to_sec()
        ages = self.tracker.track_ages(now)
        missing = self.tracker.never_reported()
        silent = sorted(a for a, age in ages.items() if age > self.tracker.config.track_timeout_s)
        if missing:
            status.summary(DiagnosticStatus.WARN, 'hedgehog(s) %s never reported' % missing)
        elif silent:
            status.summary(DiagnosticStatus.WARN, 'hedgehog(s) %s silent (growing discs)'
                           % silent)
        else:
            status.summary(DiagnosticStatus.OK, '%d obstacles' % len(self.obstacles_now))
        for key, value in (
                ('published', len(self.obstacles_now)), ('left_out', self.tracker.left_out),
                ('tracks', ','.join('%d:%.2fs' % (a, ages[a]) for a in sorted(ages))),
                ('refused_estimates', self.tracker.rejected + self.refused_frame),
                ('went_silent', self.tracker.stale_drops)):
            status.add(key, value)
        return status


def main():
    rospy.init_node(NODE)
    config, settings = read_config()
    ObstacleTrackerNode(config, settings)
    rospy.spin()
