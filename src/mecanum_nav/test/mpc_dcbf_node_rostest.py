#!/usr/bin/env python3
"""rostest: mpc_dcbf_node drives a kinematic plant (integrated here from /cmd_vel) to goals
around a static obstacle, rejects goals outside the arena or inside an obstacle, stops on stale
odometry, reports status / markers / diagnostics, takes live tuning and labels an unavoidable hit
'unsafe' (status, diagnostics ERROR, red footprint)."""
import math
import threading
import unittest

import numpy as np
import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray
from dynamic_reconfigure.client import Client
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry, Path
from visualization_msgs.msg import MarkerArray

from mecanum_common.ros.testing import CommandedRobot, ros_time_wait
from mecanum_nav import markers
from mecanum_nav.msg import ControllerStatus, Obstacle, ObstacleArray

OBSTACLE = (1.0, 0.5, 0.1)   # x, y, radius [m]
ROBOT_RADIUS = 0.235
D_SAFE = 0.03


class Plant(CommandedRobot):
    """The robot integrated at 50 Hz from the latest /cmd_vel; true clearance to OBSTACLE."""

    def __init__(self):
        CommandedRobot.__init__(self, np.zeros(3))
        self.running = True
        self.min_clearance = math.inf

    def step(self, dt):
        with self.lock:
            self.integrate(dt)
            ox, oy, r = OBSTACLE
            clearance = math.hypot(self.state[0] - ox, self.state[1] - oy) - r - ROBOT_RADIUS
            self.min_clearance = min(self.min_clearance, clearance)


def goal_msg(x, y, yaw=0.0, frame='map'):
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.header.stamp = rospy.Time.now()
    msg.pose.position.x, msg.pose.position.y = x, y
    msg.pose.orientation.z, msg.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return msg


class MpcDcbfNodeTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node('mpc_dcbf_node_rostest')
        cls.plant = Plant()
        cls.statuses = []
        cls.paths = []
        cls.marker_arrays = []
        cls.diagnostics = []
        cls.publish_odometry = True
        cls.crosser = None
        cls.pub_odom = rospy.Publisher('/robot/odometry', Odometry, queue_size=5)
        cls.pub_obstacles = rospy.Publisher('/obstacles', ObstacleArray, queue_size=5)
        cls.pub_goal = rospy.Publisher('/move_base_simple/goal', PoseStamped, queue_size=5)
        rospy.Subscriber('/cmd_vel', Twist, cls.plant.on_cmd)
        rospy.Subscriber('/mpc_dcbf/status', ControllerStatus, cls.statuses.append)
        rospy.Subscriber('/mpc_dcbf/predicted_path', Path, cls.paths.append)
        rospy.Subscriber('/mpc_dcbf/markers', MarkerArray, cls.marker_arrays.append)
        rospy.Subscriber('/diagnostics', DiagnosticArray, cls.diagnostics.append)
        cls.thread = threading.Thread(target=cls.run_plant, daemon=True)
        cls.thread.start()
        deadline = rospy.Time.now() + rospy.Duration(30)
        while not cls.statuses and rospy.Time.now() < deadline:
            rospy.sleep(0.1)
        while cls.pub_goal.get_num_connections() == 0 and rospy.Time.now() < deadline:
            rospy.sleep(0.05)

    @classmethod
    def run_plant(cls):
        rate = rospy.Rate(50)
        k = 0
        while not rospy.is_shutdown():
            cls.plant.step(0.02)
            k += 1
            if cls.publish_odometry and k % 2 == 0:
                odom = Odometry()
                odom.header.stamp = rospy.Time.now()
                odom.header.frame_id = 'map'
                odom.child_frame_id = 'base_link'
                with cls.plant.lock:
                    x, y, theta = cls.plant.state
                odom.pose.pose.position.x, odom.pose.pose.position.y = x, y
                odom.pose.pose.orientation.z = math.sin(theta / 2)
                odom.pose.pose.orientation.w = math.cos(theta / 2)
                try:
                    cls.pub_odom.publish(odom)
                except rospy.ROSException:   # shutting down
                    return
            if k % 5 == 0:
                array = ObstacleArray()
                array.header.stamp = rospy.Time.now()
                array.header.frame_id = 'map'
                ox, oy, r = OBSTACLE
                obstacle = Obstacle(id=1000, radius=r, effective_radius=r, is_static=True)
                obstacle.position.x, obstacle.position.y = ox, oy
                array.obstacles = [obstacle]
                crosser = cls.crosser
                if crosser is not None:   # (start time [s], x, y, vx, vy, radius)
                    t0, cx, cy, vx, vy, cr = crosser
                    dt = rospy.Time.now().to_sec() - t0
                    moving = Obstacle(id=11, radius=cr, effective_radius=cr, is_static=False)
                    moving.position.x, moving.position.y = cx + vx * dt, cy + vy * dt
                    moving.velocity.x, moving.velocity.y = vx, vy
                    array.obstacles.append(moving)
                try:
                    cls.pub_obstacles.publish(array)
                except rospy.ROSException:
                    return
            try:
                rate.sleep()
            except rospy.ROSInterruptException:
                return

    def wait_for(self, predicate, timeout, what):
        if not ros_time_wait(predicate, timeout):
            self.fail('timed out after %.0f s waiting for %s (last status %s)' % (
                timeout, what, self.statuses[-1] if self.statuses else None))

    def test_1_idle_without_goal(self):
        # first statuses may still say 'no /obstacles received yet' (stopped)
        self.wait_for(lambda: self.statuses[-1].mode == ControllerStatus.MODE_IDLE, 5, 'idle')
        self.assertEqual(self.plant.nonzero_cmds, 0)

    def test_2_goal_past_obstacle_reached_with_clearance(self):
        self.pub_goal.publish(goal_msg(2.0, 1.0))
        self.wait_for(lambda: self.statuses[-1].mode == ControllerStatus.MODE_SETPOINT, 5,
                      'setpoint mode')
        self.wait_for(lambda: self.statuses[-1].mode == ControllerStatus.MODE_GOAL_REACHED, 40,
                      'goal reached')
        with self.plant.lock:
            x, y, _ = self.plant.state
        self.assertLess(math.hypot(x - 2.0, y - 1.0), 0.06)
        self.assertGreaterEqual(self.plant.min_clearance, D_SAFE - 0.02)
        solving = [s for s in self.statuses if s.mode == ControllerStatus.MODE_SETPOINT]
        self.assertTrue(all(s.controller == 'mpc-dcbf' and s.num_obstacles == 1
                            for s in solving))
        self.assertTrue(any(math.isfinite(s.min_barrier) for s in solving))
        self.assertGreater(max(s.solve_time for s in solving), 0.0)
        self.assertTrue(self.paths and len(self.paths[-1].poses) == 21)
        # holding the goal with the barrier active: the controller still runs, the robot stays
        rospy.sleep(0.5)
        with self.plant.lock:
            self.assertLess(np.max(np.abs(self.plant.u)), 0.01, self.plant.u)
            before = self.plant.state.copy()
        rospy.sleep(1.0)
        with self.plant.lock:
            self.assertLess(np.linalg.norm(self.plant.state[:2] - before[:2]), 5e-3)
        held = [s for s in self.statuses[-5:] if s.mode == ControllerStatus.MODE_GOAL_REACHED]
        self.assertTrue(held and all(s.solve_time > 0 and 'goal reached' in s.solver_status
                                     for s in held), self.statuses[-1])

    def test_3_goal_outside_arena_rejected_robot_holds(self):
        self.pub_goal.publish(goal_msg(5.0, 1.0))
        self.wait_for(lambda: 'goal rejected' in self.statuses[-1].solver_status, 5,
                      'rejection')
        self.assertEqual(self.statuses[-1].mode, ControllerStatus.MODE_STOPPED)
        self.assertIn('outside the arena', self.statuses[-1].solver_status)
        with self.plant.lock:
            before = self.plant.state.copy()
        rospy.sleep(1.0)
        with self.plant.lock:
            self.assertLess(np.linalg.norm(self.plant.state - before), 2e-3)
        # holding with the controller running (barrier active), not a bare zero command
        self.assertGreater(self.statuses[-1].solve_time, 0.0)

    def test_4_goal_inside_obstacle_rejected(self):
        self.pub_goal.publish(goal_msg(1.05, 0.55))
        self.wait_for(lambda: 'safety circle of obstacle 1000' in self.statuses[-1].solver_status,
                      5, 'rejection')
        self.pub_goal.publish(goal_msg(1.0, 1.0, frame='odom'))
        self.wait_for(lambda: "frame 'odom'" in self.statuses[-1].solver_status, 5, 'rejection')

    def test_5_markers_and_diagnostics(self):
        self.pub_goal.publish(goal_msg(1.5, 1.5))
        self.wait_for(lambda: self.statuses[-1].mode == ControllerStatus.MODE_SETPOINT, 5,
                      'setpoint')
        del self.marker_arrays[:]
        self.wait_for(lambda: len(self.marker_arrays) > 3, 5, 'markers')
        namespaces = {m.ns for m in self.marker_arrays[-1].markers if m.ns}
        expected = set(markers.CONTROLLER_NAMESPACES) - {markers.NS_PREDICTED_OBSTACLES} - \
            set(markers.CONDITIONAL_NAMESPACES)
        self.assertTrue(expected <= namespaces, namespaces)
        self.assertEqual(self.marker_arrays[-1].markers[0].action, 3)  # DELETEALL first
        names = {s.name for d in self.diagnostics for s in d.status}
        self.assertIn('mpc_dcbf: controller', names)

    def test_6_live_tuning(self):
        client = Client('/mpc_dcbf', timeout=10)
        config = client.update_configuration({'gamma': 0.3, 'v_max': 0.2, 'q_theta': 20.0})
        self.assertAlmostEqual(config['gamma'], 0.3)
        self.wait_for(lambda: any(kv.key == 'gamma' and kv.value == '0.3' for d in
                                  self.diagnostics[-20:] for s in d.status for kv in s.values),
                      5, 'gamma 0.3 in diagnostics')
        # R must be > 0 (the core's validation): rejected, the running value comes back
        before = config['r_omega']
        self.assertGreater(before, 0.0)
        config = client.update_configuration({'r_omega': 0.0})
        self.assertAlmostEqual(config['r_omega'], before)
        self.assertAlmostEqual(config['gamma'], 0.3)
        # speeds follow the new limit
        self.pub_goal.publish(goal_msg(0.5, 1.8))
        rospy.sleep(2.0)
        self.assertLessEqual(max(abs(self.plant.u[0]), abs(self.plant.u[1])), 0.2 + 1e-6)

    def test_7_stale_odometry_stops_within_half_a_second(self):
        self.pub_goal.publish(goal_msg(2.0, 2.0))
        self.wait_for(lambda: self.plant.nonzero_cmds > 0 and
                      np.any(self.plant.u != 0), 5, 'motion')
        type(self).publish_odometry = False
        stopped_at = rospy.Time.now()
        rospy.sleep(0.5)
        with self.plant.lock:
            u = self.plant.u.copy()
            count = self.plant.nonzero_cmds
        self.assertTrue(np.all(u == 0.0), u)
        rospy.sleep(1.0)
        self.assertEqual(self.plant.nonzero_cmds, count)
        stale = [s for s in self.statuses if s.header.stamp > stopped_at and
                 "Haven't received /robot/odometry" in s.solver_status]
        self.assertTrue(stale)
        self.assertTrue(any(s.level == 2 for d in self.diagnostics for s in d.status
                            if s.name == 'mpc_dcbf: controller'))
        type(self).publish_odometry = True
        self.wait_for(lambda: np.any(self.plant.u != 0), 5, 'resume')

    def test_8_path_is_tracked_to_its_end(self):
        pub = rospy.Publisher('/mpc_dcbf/path', Path, queue_size=1, latch=True)
        with self.plant.lock:
            x, y, _ = self.plant.state
        path = Path()
        path.header.frame_id = 'map'
        for px, py in ((x, y), (1.6, 2.0), (1.6, 1.6)):
            path.poses.append(goal_msg(px, py))
        rospy.sleep(0.5)
        pub.publish(path)
        self.wait_for(lambda: self.statuses[-1].mode == ControllerStatus.MODE_TRAJECTORY, 5,
                      'trajectory mode')
        self.wait_for(lambda: self.statuses[-1].mode == ControllerStatus.MODE_GOAL_REACHED, 40,
                      'end of the path')
        with self.plant.lock:
            x, y, _ = self.plant.state
        self.assertLess(math.hypot(x - 1.6, y - 1.6), 0.06)


    def test_9_an_unavoidable_hit_is_unsafe_error_and_red(self):
        # A 0.2 m obstacle arriving at 1.5 m/s at the robot (0.26 m/s): nothing satisfies the
        # barrier. The steps before contact say so: ~status safety 'unsafe', diagnostics ERROR
        # naming it, the footprint drawn in the violated colour (issue 18, part 2).
        with self.plant.lock:
            x, y, _ = self.plant.state
        start = rospy.Time.now()
        del self.marker_arrays[:]
        type(self).crosser = (start.to_sec(), x + 1.0, y, -1.5, 0.0, 0.2)
        try:
            self.wait_for(lambda: any(st.safety == 'unsafe' and st.header.stamp > start
                                      for st in self.statuses[-30:]), 5, "safety 'unsafe'")
            self.wait_for(lambda: any(st.name == 'mpc_dcbf: controller' and st.level == 2 and
                                      'unsafe' in st.message for d in self.diagnostics[-30:]
                                      for st in d.status), 5, 'diagnostics ERROR')
            red = markers.COLOURS[markers.safety_colours('unsafe')[0]]
            self.wait_for(lambda: any(
                m.ns == markers.NS_FOOTPRINT and m.header.stamp > start and
                abs(m.color.r - red[0]) < 1e-6 and abs(m.color.g - red[1]) < 1e-6
                for a in self.marker_arrays for m in a.markers), 5, 'a red footprint')
        finally:
            type(self).crosser = None


if __name__ == '__main__':
    rostest.rosrun('mecanum_nav', 'mpc_dcbf_closed_loop', MpcDcbfNodeTest)
