#!/usr/bin/env python3
"""rostest: sim_base + base_node integrate a commanded strafe on the simulated clock."""
import math
import threading
import time
import unittest

import rospy
import rostest
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState


def yaw_of(q):
    return 2.0 * math.atan2(q.z, q.w)


class SimStrafeTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node('sim_strafe_rostest')
        cls.speed = rospy.get_param('~speed')
        cls.lock = threading.Lock()
        cls.odom = None
        cls.truth = None
        cls.wheel_states = None
        cls.clock_samples = []
        cls.pub = rospy.Publisher('/cmd_vel', Twist, queue_size=10)
        rospy.Subscriber('/odom', Odometry, lambda m: setattr(cls, 'odom', m))
        rospy.Subscriber('/sim/ground_truth', Odometry, lambda m: setattr(cls, 'truth', m))
        rospy.Subscriber('/wheel_states', JointState, lambda m: setattr(cls, 'wheel_states', m))
        rospy.Subscriber('/clock', Clock, cls.on_clock)
        cls.diagnostics = {}
        rospy.Subscriber('/diagnostics', DiagnosticArray, cls.on_diag)
        deadline = time.time() + 20.0
        while time.time() < deadline and (cls.odom is None or cls.truth is None
                                          or cls.pub.get_num_connections() == 0):
            time.sleep(0.05)

    @classmethod
    def on_clock(cls, msg):
        with cls.lock:
            cls.clock_samples.append((time.monotonic(), msg.clock.to_sec()))

    @classmethod
    def on_diag(cls, msg):
        for status in msg.status:
            with cls.lock:
                cls.diagnostics[status.name] = status

    def test_a_clock_runs_at_requested_speed(self):
        self.assertIsNotNone(self.truth, 'no /sim/ground_truth')
        with self.lock:
            start = self.clock_samples[-1]
        time.sleep(1.0)
        with self.lock:
            end = self.clock_samples[-1]
        ratio = (end[1] - start[1]) / (end[0] - start[0])
        rospy.loginfo('simulated / wall time ratio %.3f (speed %.2f)', ratio, self.speed)
        self.assertGreater(ratio, 0.8 * self.speed)
        self.assertLess(ratio, 1.2 * self.speed)
        # The other nodes stamp with that clock.
        self.assertAlmostEqual(self.odom.header.stamp.to_sec(), end[1], delta=0.5)
        with self.lock:
            sim_status = self.diagnostics.get('sim_base: simulated base')
            base_status = self.diagnostics.get('base_node: command watchdog and odometry')
            rate_statuses = [self.diagnostics.get('base_node: /wheel_cmd topic status'),
                             self.diagnostics.get('sim_base: /wheel_states topic status')]
        self.assertIsNotNone(sim_status, 'no sim_base diagnostics: %s' % list(self.diagnostics))
        self.assertIsNotNone(base_status, 'no base_node diagnostics: %s' % list(self.diagnostics))
        values = {kv.key: kv.value for kv in sim_status.values}
        self.assertAlmostEqual(float(values['achieved_speed']), self.speed, delta=0.3 * self.speed)
        self.assertEqual(sim_status.hardware_id, 'simulation')
        self.assertIn('watchdog_state', {kv.key for kv in base_status.values})
        self.assertEqual(base_status.hardware_id, 'mecanum_base')
        # diagnostic_updater's frequency tasks count the publications (2 = no events at all).
        for status in rate_statuses:
            self.assertIsNotNone(status, 'missing topic status: %s' % list(self.diagnostics))
            self.assertLess(status.level, 2, status)
            self.assertIn('Actual frequency (Hz)', {kv.key for kv in status.values})

    def test_b_one_second_strafe_moves_two_decimetres_left(self):
        self.assertIsNotNone(self.odom, 'no /odom')
        truth0 = self.truth.pose.pose
        self.assertAlmostEqual(truth0.position.x, 0.5, places=6)
        self.assertAlmostEqual(truth0.position.y, 0.3, places=6)
        self.assertAlmostEqual(yaw_of(truth0.orientation), math.pi / 2, places=6)
        odom0 = self.odom.pose.pose
        self.assertEqual(self.odom.header.frame_id, 'odom')
        self.assertEqual(self.odom.child_frame_id, 'base_link')
        self.assertEqual(self.truth.header.frame_id, 'map')

        strafe = Twist()
        strafe.linear.y = 0.2
        rate = rospy.Rate(50)
        t0 = rospy.Time.now()
        while (rospy.Time.now() - t0).to_sec() < 1.0 - 0.01:
            self.pub.publish(strafe)
            rate.sleep()
        for _ in range(5):
            self.pub.publish(Twist())
            rate.sleep()
        mid_twist = self.truth.twist.twist
        rospy.sleep(0.5)   # simulated time: the wheel lag settles
        odom1 = self.odom.pose.pose
        truth1 = self.truth.pose.pose
        rospy.loginfo('strafe: odom dx %.4f dy %.4f, truth dx %.4f dy %.4f',
                      odom1.position.x - odom0.position.x, odom1.position.y - odom0.position.y,
                      truth1.position.x - truth0.position.x, truth1.position.y - truth0.position.y)
        # Body-left while facing +y in the map is map -x; in odom (starting at yaw 0) it is +y.
        self.assertAlmostEqual(odom1.position.y - odom0.position.y, 0.2, delta=0.01)
        self.assertAlmostEqual(odom1.position.x - odom0.position.x, 0.0, delta=0.002)
        self.assertAlmostEqual(truth1.position.x - truth0.position.x, -0.2, delta=0.01)
        self.assertAlmostEqual(truth1.position.y - truth0.position.y, 0.0, delta=0.002)
        self.assertAlmostEqual(yaw_of(truth1.orientation), math.pi / 2, delta=1e-3)
        # Ground-truth twist is in the body frame.
        self.assertLess(abs(mid_twist.linear.x), 0.01)
        self.assertTrue(all(abs(v) < 1e-3 for v in self.wheel_states.velocity))


if __name__ == '__main__':
    rostest.rosrun('mecanum_base', 'sim_strafe_rostest', SimStrafeTest)
