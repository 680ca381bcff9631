#!/usr/bin/env python3
"""rostest: mpc_dcbf_node enforces the barrier in every mode. A kinematic plant (integrated here
from /cmd_vel) starts idle (no goal ever given) while an obstacle drives through its position:
the robot yields (true clearance >= d_safe - 5 mm) and comes back. The operator stop (~stop)
commands zero even with an obstacle coming; a large yaw std in the odometry covariance holds the
robot ("heading uncertain", WARN) while an obstacle is near, makes straight heading-acquisition
moves (two, then holds) when the area is clear, and a small yaw std lets it drive."""
import math
import threading
import unittest

import numpy as np
import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry, Path
from visualization_msgs.msg import Marker, MarkerArray
from std_msgs.msg import Bool

from mecanum_common.ros.testing import CommandedRobot, ros_time_wait
from mecanum_nav.msg import ControllerStatus, Obstacle, ObstacleArray

ROBOT_RADIUS = 0.235      # ControllerSettings defaults (no scenario, no controller_config)
D_SAFE = 0.03
START = (1.0, 1.0, 0.0)
OBSTACLE_RADIUS = 0.1
OBSTACLE_SPEED = 0.15     # [m/s] in +x along y = 1.05 (through the robot, 5 cm off its centre)


class World(CommandedRobot):
    """The robot integrated at 50 Hz from the latest /cmd_vel, one obstacle that moves when
    started and optional static ones; true clearance measured every step."""

    def __init__(self):
        CommandedRobot.__init__(self, START)
        self.obstacle = np.array([0.2, 1.05])
        self.obstacle_velocity = np.zeros(2)
        self.min_clearance = math.inf
        self.min_static_clearance = math.inf
        self.statics = []            # (x, y, radius) of static obstacles, published with it
        self.yaw_variance = 0.0

    def step(self, dt):
        with self.lock:
            self.integrate(dt)
            self.obstacle = self.obstacle + dt * self.obstacle_velocity
            clearance = np.hypot(*(self.state[:2] - self.obstacle)) - OBSTACLE_RADIUS - \
                ROBOT_RADIUS
            self.min_clearance = min(self.min_clearance, clearance)
            for sx, sy, radius in self.statics:
                self.min_static_clearance = min(self.min_static_clearance, np.hypot(
                    self.state[0] - sx, self.state[1] - sy) - radius - ROBOT_RADIUS)


class MpcDcbfHoldTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node('mpc_dcbf_node_hold_rostest')
        cls.world = World()
        cls.statuses = []
        cls.diagnostics = []
        cls.pub_odom = rospy.Publisher('/robot/odometry', Odometry, queue_size=5)
        cls.pub_obstacles = rospy.Publisher('/obstacles', ObstacleArray, queue_size=5)
        cls.pub_goal = rospy.Publisher('/move_base_simple/goal', PoseStamped, queue_size=5)
        cls.pub_stop = rospy.Publisher('/mpc_dcbf/stop', Bool, queue_size=1, latch=True)
        rospy.Subscriber('/cmd_vel', Twist, cls.world.on_cmd)
        rospy.Subscriber('/mpc_dcbf/status', ControllerStatus, cls.statuses.append)
        rospy.Subscriber('/diagnostics', DiagnosticArray, cls.diagnostics.append)
        threading.Thread(target=cls.run_world, daemon=True).start()
        deadline = rospy.Time.now() + rospy.Duration(60)
        while not (cls.statuses and cls.statuses[-1].mode == ControllerStatus.MODE_IDLE) and \
                rospy.Time.now() < deadline:
            rospy.sleep(0.1)

    @classmethod
    def run_world(cls):
        rate = rospy.Rate(50)
        k = 0
        world = cls.world
        while not rospy.is_shutdown():
            world.step(0.02)
            k += 1
            with world.lock:
                x, y, theta = world.state
                ox, oy = world.obstacle
                vx, vy = world.obstacle_velocity
                yaw_variance = world.yaw_variance
            try:
                if k % 2 == 0:
                    odom = Odometry()
                    odom.header.stamp = rospy.Time.now()
                    odom.header.frame_id = 'map'
                    odom.child_frame_id = 'base_link'
                    odom.pose.pose.position.x, odom.pose.pose.position.y = x, y
                    odom.pose.pose.orientation.z = math.sin(theta / 2)
                    odom.pose.pose.orientation.w = math.cos(theta / 2)
                    covariance = [0.0] * 36
                    covariance[0] = covariance[7] = 1e-4
                    covariance[35] = yaw_variance
                    odom.pose.covariance = covariance
                    cls.pub_odom.publish(odom)
                if k % 5 == 0:
                    array = ObstacleArray()
                    array.header.stamp = rospy.Time.now()
                    array.header.frame_id = 'map'
                    obstacle = Obstacle(id=11, radius=OBSTACLE_RADIUS,
                                        effective_radius=OBSTACLE_RADIUS, is_static=False)
                    obstacle.position.x, obstacle.position.y = ox, oy
                    obstacle.velocity.x, obstacle.velocity.y = vx, vy
                    array.obstacles = [obstacle]
                    with world.lock:
                        statics = list(world.statics)
                    for index, (sx, sy, radius) in enumerate(statics):
                        static = Obstacle(id=1000 + index, radius=radius, effective_radius=radius,
                                          is_static=True)
                        static.position.x, static.position.y = sx, sy
                        array.obstacles.append(static)
                    cls.pub_obstacles.publish(array)
                rate.sleep()
            except (rospy.ROSException, rospy.ROSInterruptException):   # shutting down
                return

    def wait_for(self, predicate, timeout, what):
        if not ros_time_wait(predicate, timeout):
            self.fail('timed out after %.0f s waiting for %s (last status %s)' % (
                timeout, what, self.statuses[-1] if self.statuses else None))

    def move_obstacle(self, position, velocity):
        with self.world.lock:
            self.world.obstacle = np.array(position, dtype=float)
            self.world.obstacle_velocity = np.array(velocity, dtype=float)
            self.world.min_clearance = math.inf

    def test_1_idle_robot_yields_to_an_obstacle_driving_through_it_and_returns(self):
        self.assertEqual(self.statuses[-1].mode, ControllerStatus.MODE_IDLE)
        self.assertIn('no goal', self.statuses[-1].solver_status)
        self.move_obstacle((0.2, 1.05), (OBSTACLE_SPEED, 0.0))
        # the obstacle passes x = 1 after 5.3 s and is 0.7 m past the robot after 10 s
        rospy.sleep(10.0)
        with self.world.lock:
            clearance = self.world.min_clearance
            pushed_off = self.world.nonzero_cmds
        self.move_obstacle((1.7, 1.05), (0.0, 0.0))
        self.assertGreaterEqual(clearance, D_SAFE - 0.005, 'true clearance %.3f m' % clearance)
        self.assertGreater(pushed_off, 0, 'the robot never moved: the barrier is not enforced')
        held = [s for s in self.statuses if s.mode == ControllerStatus.MODE_IDLE and
                s.num_obstacles == 1]
        self.assertTrue(held and all(s.solve_time > 0.0 for s in held[-20:]))
        self.wait_for(lambda: np.hypot(*(self.world.state[:2] - START[:2])) < 0.05, 20,
                      'the robot back at its start pose')
        self.assertEqual(self.statuses[-1].mode, ControllerStatus.MODE_IDLE)

    def test_2_operator_stop_commands_zero_and_resume_holds_again(self):
        self.pub_stop.publish(Bool(data=True))
        self.wait_for(lambda: self.statuses[-1].solver_status == 'operator stop', 5,
                      'operator stop status')
        self.assertEqual(self.statuses[-1].mode, ControllerStatus.MODE_STOPPED)
        rospy.sleep(0.3)
        with self.world.lock:
            count = self.world.nonzero_cmds
        # an obstacle coming now does not move the stopped robot
        self.move_obstacle((1.7, 1.0), (-OBSTACLE_SPEED, 0.0))
        rospy.sleep(2.0)
        self.assertEqual(self.world.nonzero_cmds, count)
        self.assertTrue(all(s.mode == ControllerStatus.MODE_STOPPED for s in self.statuses[-5:]))
        self.assertTrue(any(s.name == 'mpc_dcbf: controller' and s.level == 1 and
                            'operator stop' in s.message
                            for d in self.diagnostics[-10:] for s in d.status))
        self.move_obstacle((2.3, 2.3), (0.0, 0.0))
        self.pub_stop.publish(Bool(data=False))
        self.wait_for(lambda: self.statuses[-1].mode == ControllerStatus.MODE_IDLE, 5,
                      'idle again')

    def moved_since(self, start):
        with self.world.lock:
            return float(np.hypot(*(self.world.state[:2] - start[:2])))

    def test_3_uncertain_heading_holds_when_boxed_in_acquires_when_clear_drives_when_known(self):
        with self.world.lock:   # an obstacle parked 0.6 m away: no room for an acquisition move
            self.world.obstacle_velocity = np.zeros(2)
            self.world.obstacle = self.world.state[:2] + np.array([0.0, 0.6])
            self.world.yaw_variance = 0.5 ** 2
            start = self.world.state.copy()
        self.pub_goal.publish(self.goal(0.5, 0.5))
        self.wait_for(lambda: 'no room for a heading-acquisition move' in
                      self.statuses[-1].solver_status, 5, 'heading uncertain, no room')
        self.assertEqual(self.statuses[-1].mode, ControllerStatus.MODE_SETPOINT)
        rospy.sleep(1.5)
        self.assertLess(self.moved_since(start), 0.03)   # driving would cover ~0.39 m in 1.5 s
        self.assertTrue(any(s.name == 'mpc_dcbf: controller' and s.level == 1 and
                            'heading uncertain' in s.message
                            for d in self.diagnostics[-10:] for s in d.status))
        # Room around the robot: straight moves along its (unknown to the node) heading only.
        with self.world.lock:
            self.world.obstacle = np.array([2.4, 2.4])
            start = self.world.state.copy()
        self.wait_for(lambda: 'heading acquisition move 1' in self.statuses[-1].solver_status,
                      5, 'first heading-acquisition move')
        rospy.sleep(1.5)
        with self.world.lock:
            u = self.world.u.copy()
            state = self.world.state.copy()
        self.assertAlmostEqual(u[0], 0.1, places=6)
        self.assertEqual((u[1], u[2]), (0.0, 0.0))
        moved = state[:2] - start[:2]
        self.assertGreater(np.hypot(*moved), 0.08)
        heading = np.array([math.cos(start[2]), math.sin(start[2])])
        self.assertGreater(float(moved @ heading), 0.99 * np.hypot(*moved))   # straight ahead
        # Two moves of 0.4 m, then it gives up and holds.
        self.wait_for(lambda: 'no heading after 2 acquisition moves' in
                      self.statuses[-1].solver_status, 20, 'giving up after two moves')
        self.assertLess(self.moved_since(start), 0.85)
        with self.world.lock:
            start = self.world.state.copy()
        rospy.sleep(1.0)
        self.assertLess(self.moved_since(start), 0.03)
        # A confident heading: tracking to the goal.
        with self.world.lock:
            self.world.yaw_variance = 0.05 ** 2
        self.wait_for(lambda: self.moved_since(start) > 0.1, 10,
                      'driving once the heading is confident')
        self.wait_for(lambda: self.statuses[-1].mode == ControllerStatus.MODE_GOAL_REACHED, 30,
                      'goal reached')

    def test_4_clicked_goal_behind_a_wall_of_static_obstacles_is_reached_around_it(self):
        reference_paths, candidate_markers = [], []
        rospy.Subscriber('/mpc_dcbf/reference_path', Path, reference_paths.append)

        def on_markers(msg):
            candidate_markers.extend(m for m in msg.markers if m.ns == 'homotopy_candidates')
        rospy.Subscriber('/mpc_dcbf/markers', MarkerArray, on_markers)
        with self.world.lock:
            self.world.yaw_variance = 0.05 ** 2
            self.world.obstacle, self.world.obstacle_velocity = np.array([2.4, -0.4]), np.zeros(2)
            start = self.world.state.copy()
            # Two static obstacles whose safety circles overlap across the straight line.
            mid = start[:2] + 0.5 * (np.array([1.9, 1.9]) - start[:2])
            self.world.statics = [(mid[0] - 0.07, mid[1] + 0.07, 0.12),
                                  (mid[0] + 0.07, mid[1] - 0.07, 0.12)]
            self.world.min_static_clearance = math.inf
        rospy.sleep(0.5)
        self.pub_goal.publish(self.goal(1.9, 1.9))
        self.wait_for(lambda: self.statuses[-1].mode == ControllerStatus.MODE_SETPOINT and
                      self.statuses[-1].distance_to_goal > 0.5, 5, 'driving to the new goal')
        self.wait_for(lambda: reference_paths and len(reference_paths[-1].poses) > 2, 10,
                      'a planned path on ~reference_path')
        self.wait_for(lambda: self.statuses[-1].mode == ControllerStatus.MODE_GOAL_REACHED, 60,
                      'goal behind the wall reached')
        with self.world.lock:
            clearance = self.world.min_static_clearance
            statics = list(self.world.statics)
        self.assertGreaterEqual(clearance, D_SAFE - 0.005)
        # The path went round: its farthest point from the straight line is beyond the wall.
        line = np.array([1.9, 1.9]) - start[:2]
        normal = np.array([-line[1], line[0]]) / np.hypot(*line)
        offsets = [abs(float((np.array([p.pose.position.x, p.pose.position.y]) - start[:2])
                             @ normal)) for p in reference_paths[-1].poses]
        self.assertGreater(max(offsets), 0.4)
        self.assertEqual(len(statics), 2)
        # A clicked goal runs with goal_homotopy_candidates = 3, but the candidates are
        # topologies around movers: the side of a static wall is the planned path's, so none
        # were solved or drawn here.
        self.assertFalse(any(m.action == Marker.ADD and m.points for m in candidate_markers),
                         'homotopy candidates drawn round static obstacles only')

    def test_5_goal_walled_in_is_refused_with_no_collision_free_path(self):
        with self.world.lock:
            start = self.world.state.copy()
            self.assertGreater(np.hypot(start[0] - 0.8, start[1] - 0.8), 1.0)   # outside the ring
            # A ring of 8 obstacles 0.6 m round the goal: the goal itself is clear of every
            # safety circle (0.365 m), but neighbouring circles overlap (0.46 m apart).
            goal = np.array([0.8, 0.8])
            self.world.statics = [(goal[0] + 0.6 * math.cos(a), goal[1] + 0.6 * math.sin(a),
                                   0.1) for a in np.linspace(0, 2 * math.pi, 9)[:-1]]
        rospy.sleep(0.5)
        self.pub_goal.publish(self.goal(*goal))
        self.wait_for(lambda: self.statuses[-1].mode == ControllerStatus.MODE_STOPPED and
                      'goal rejected' in self.statuses[-1].solver_status, 10, 'refused goal')
        text = self.statuses[-1].solver_status
        self.assertIn('no collision-free path', text)
        rospy.sleep(1.0)
        self.assertLess(self.moved_since(start), 0.03)
        with self.world.lock:
            self.world.statics = []

    def test_6_goal_an_obstacle_parks_on_is_reported_stalled_then_reached(self):
        with self.world.lock:
            self.world.statics = []
            start = self.world.state.copy()
            self.world.obstacle, self.world.obstacle_velocity = np.array([2.4, -0.4]), np.zeros(2)
            self.world.min_clearance = math.inf
        goal = start[:2] + np.array([-0.9, 0.0])
        self.pub_goal.publish(self.goal(*goal))
        self.wait_for(lambda: self.statuses[-1].mode == ControllerStatus.MODE_SETPOINT and
                      self.statuses[-1].distance_to_goal > 0.5, 5, 'driving to the new goal')
        with self.world.lock:   # an obstacle parks on the goal: it cannot be reached
            self.world.obstacle = goal + np.array([0.0, 0.05])
        self.wait_for(lambda: self.statuses[-1].mode == ControllerStatus.MODE_STALLED, 20,
                      'MODE_STALLED')
        # the navigator names why: the obstacle's safety circle covers the goal
        self.assertIn('goal taken: obstacle', self.statuses[-1].solver_status)
        self.assertTrue(any(s.name == 'mpc_dcbf: controller' and s.level == 1 and
                            'goal taken' in s.message
                            for d in self.diagnostics[-10:] for s in d.status))
        with self.world.lock:
            clearance = self.world.min_clearance
            self.world.obstacle = np.array([2.4, -0.4])   # it leaves
        self.assertGreaterEqual(clearance, D_SAFE - 0.005)
        self.wait_for(lambda: self.statuses[-1].mode == ControllerStatus.MODE_GOAL_REACHED, 40,
                      'goal reached once the obstacle left')

    @staticmethod
    def goal(x, y):
        msg = PoseStamped()
        msg.header.frame_id = 'map'
        msg.header.stamp = rospy.Time.now()
        msg.pose.position.x, msg.pose.position.y = x, y
        msg.pose.orientation.w = 1.0
        return msg


if __name__ == '__main__':
    rostest.rosrun('mecanum_nav', 'mpc_dcbf_hold', MpcDcbfHoldTest)
