#!/usr/bin/env python3
"""rostest: hedge_bridge survives malformed input, goes stale without fixes, recovers when lost.

The test node plays the driver and the base directly: /odom for a robot standing at (1.0, 1.0)
and hedge_pos_ang fixes of hedgehog 5 at 10 Hz with device-style timestamps. Then

1. a burst of bad samples (flag bit 0, NaN, inf, a 10 m jump, scattered 1 m jumps inside the
   arena, repeated and backwards timestamps) between the good fixes: the node stays alive, keeps
   publishing, the estimate does not move and every rejection reason is counted in /diagnostics;
2. the fixes stop: after ~stale_timeout_s no /robot/odometry is published and /diagnostics says
   ERROR; fixes resume: publishing resumes;
3. the robot is "kidnapped" to (1.6, 1.0) without odometry seeing it: after a few consistent
   rejected fixes the estimate re-initialises there;
4. /odom stops and /cmd_vel drives the robot: the commanded twist predicts the motion.
"""
import math
import threading
import unittest

import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry

from marvelmind_nav.msg import hedge_pos_ang

ROBOT = (1.0, 1.0)


class BridgeInputTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node('bridge_input_test')
        cls.lock = threading.Lock()
        cls.estimates = []
        cls.robot_status = []
        cls.position = list(ROBOT)
        cls.fixes_on = True
        cls.odom_on = True
        cls.velocity = (0.0, 0.0)
        cls.device_ms = 777000
        cls.boot_s = rospy.Time.now().to_sec()
        cls.pub_fix = rospy.Publisher('hedge_pos_ang', hedge_pos_ang, queue_size=100)
        cls.pub_odom = rospy.Publisher('/odom', Odometry, queue_size=10)
        cls.pub_cmd = rospy.Publisher('/cmd_vel', Twist, queue_size=10)
        rospy.Subscriber('/robot/odometry', Odometry, cls._on_estimate, queue_size=100)
        rospy.Subscriber('/diagnostics', DiagnosticArray, cls._on_diag, queue_size=20)
        rospy.sleep(1.0)
        cls.odom_timer = rospy.Timer(rospy.Duration(0.02), cls._on_odom)
        cls.fix_timer = rospy.Timer(rospy.Duration(0.1), cls._on_fix_tick)

    @classmethod
    def tearDownClass(cls):
        cls.odom_timer.shutdown()
        cls.fix_timer.shutdown()

    @classmethod
    def _on_odom(cls, _event):
        if not cls.odom_on:
            return
        odom = Odometry()
        odom.header.stamp, odom.header.frame_id, odom.child_frame_id = \
            rospy.Time.now(), 'odom', 'base_link'
        odom.pose.pose.orientation.w = 1.0
        cls.pub_odom.publish(odom)

    @classmethod
    def _next_stamp(cls):
        """Device clock: ms since a made-up wake-up, following ROS time like a real hedgehog."""
        with cls.lock:
            now_ms = 777000 + int((rospy.Time.now().to_sec() - cls.boot_s) * 1000.0)
            cls.device_ms = max(cls.device_ms + 1, now_ms)
            return cls.device_ms

    @classmethod
    def send(cls, x, y, flags=0x02, stamp_ms=None):
        stamp_ms = cls._next_stamp() if stamp_ms is None else stamp_ms
        cls.pub_fix.publish(hedge_pos_ang(address=5, timestamp_ms=stamp_ms, x_m=x, y_m=y,
                                          z_m=0.3, flags=flags, angle=0.0))

    @classmethod
    def _on_fix_tick(cls, _event):
        if cls.fixes_on:
            cls.position = [cls.position[0] + 0.1 * cls.velocity[0],
                            cls.position[1] + 0.1 * cls.velocity[1]]
            cls.send(*cls.position)

    @classmethod
    def _on_estimate(cls, msg):
        with cls.lock:
            cls.estimates.append((rospy.Time.now().to_sec(), msg.pose.pose.position.x,
                                  msg.pose.pose.position.y, msg.twist.twist.linear.x))

    @classmethod
    def _on_diag(cls, msg):
        with cls.lock:
            for s in msg.status:
                if s.name == 'hedge_bridge: robot localisation':
                    cls.robot_status.append((rospy.Time.now().to_sec(), s))

    def latest_estimate(self):
        with self.lock:
            return self.estimates[-1] if self.estimates else None

    def estimates_since(self, t):
        with self.lock:
            return [e for e in self.estimates if e[0] >= t]

    def latest_status(self, after):
        deadline = rospy.Time.now().to_sec() + 3.0
        while rospy.Time.now().to_sec() < deadline:
            with self.lock:
                fresh = [s for t, s in self.robot_status if t > after]
            if fresh:
                return fresh[-1]
            rospy.sleep(0.1)
        self.fail('no diagnostics from hedge_bridge')

    def test_1_malformed_burst_leaves_estimate_unmoved(self):
        rospy.sleep(3.0)
        before = self.latest_estimate()
        self.assertIsNotNone(before, 'hedge_bridge publishes /robot/odometry')
        self.assertAlmostEqual(before[1], ROBOT[0], delta=0.01)
        self.assertAlmostEqual(before[2], ROBOT[1], delta=0.01)
        counts_before = {kv.key: int(kv.value) for kv in
                         self.latest_status(rospy.Time.now().to_sec()).values
                         if kv.value.lstrip('-').isdigit()}
        t_burst = rospy.Time.now().to_sec()
        for _ in range(10):
            self.send(2.0, 2.0, flags=0x03)                  # coordinates unavailable
            self.send(math.nan, 1.0)
            self.send(1.0, math.inf)
            self.send(11.0, 1.0)                             # 10 m jump, outside the arena
            rospy.sleep(0.01)
        type(self).fixes_on = False              # the timestamp attacks need a known last stamp
        rospy.sleep(0.2)
        self.send(*ROBOT)
        last = self.device_ms
        rospy.sleep(0.05)
        for _ in range(5):
            self.send(2.0, 0.0, stamp_ms=last)               # repeated timestamp
        for k in range(4):
            self.send(0.0, 2.0, stamp_ms=last - 10 + k)      # backwards timestamps (same clock)
        for k in range(4):
            # 1 s back: does not fit the clock sync (another clock on the address): held out
            self.send(0.0, 2.0, stamp_ms=last - 1000 + k)
        for x, y in ((2.0, 2.0), (0.0, 0.0), (2.0, 0.0), (0.0, 2.0)):
            self.send(x, y)                                  # inconsistent 1.4 m jumps
            rospy.sleep(0.05)
        type(self).fixes_on = True
        rospy.sleep(1.5)
        after = self.latest_estimate()
        self.assertGreater(after[0], t_burst + 1.0, 'node still publishing after the burst')
        during = self.estimates_since(t_burst)
        self.assertGreater(len(during), 25, 'still publishing (50 Hz, fewer on a loaded machine)')
        worst = max(math.hypot(e[1] - ROBOT[0], e[2] - ROBOT[1]) for e in during)
        self.assertLess(worst, 0.01, 'the estimate did not move')
        status = self.latest_status(rospy.Time.now().to_sec())
        self.assertEqual(status.level, 0, status.message)
        counts = {kv.key: int(kv.value) for kv in status.values if kv.value.lstrip('-').isdigit()}
        expected = {'coordinates_unavailable': 10, 'not_finite': 20, 'outside_arena': 10,
                    'repeated_timestamp': 5, 'backwards_timestamp': 4, 'foreign_clock': 4,
                    'outlier': 4}
        for reason, n in expected.items():
            self.assertEqual(counts[reason] - counts_before.get(reason, 0), n, reason)
        self.assertEqual(counts['robot_reinitialised'], 0)

    def test_2_stale_stops_publication_and_recovers(self):
        type(self).fixes_on = False
        t_stop = rospy.Time.now().to_sec()
        rospy.sleep(1.5)                    # stale_timeout_s = 1.0 in the launch file
        t_check = rospy.Time.now().to_sec()
        rospy.sleep(1.0)
        self.assertEqual(self.estimates_since(t_check), [],
                         'no fresh-looking /robot/odometry while stale')
        status = self.latest_status(t_check)
        self.assertEqual(status.level, 2)
        self.assertIn('stale', status.message)
        self.assertGreater(len(self.estimates_since(t_stop)), 20, 'published until stale')
        type(self).fixes_on = True
        t_resume = rospy.Time.now().to_sec()
        rospy.sleep(1.5)
        self.assertGreater(len(self.estimates_since(t_resume)), 20)
        self.assertEqual(self.latest_status(rospy.Time.now().to_sec()).level, 0)

    def test_3_kidnapped_robot_reinitialises(self):
        before = {kv.key: kv.value for kv in
                  self.latest_status(rospy.Time.now().to_sec()).values}
        type(self).position = [1.6, 1.0]
        rospy.sleep(2.0)
        est = self.latest_estimate()
        self.assertAlmostEqual(est[1], 1.6, delta=0.02)
        self.assertAlmostEqual(est[2], 1.0, delta=0.02)
        status = self.latest_status(rospy.Time.now().to_sec())
        counts = {kv.key: kv.value for kv in status.values}
        # A consistent run of rejected fixes re-initialises; on a machine so loaded that the fixes
        # paused past stale_timeout_s, the first fix after the pause relocates instead.
        keys = ('robot_reinitialised', 'relocated_after_stale')
        self.assertGreater(sum(int(counts[k]) for k in keys), sum(int(before[k]) for k in keys))

    def test_4_commanded_twist_used_without_odometry(self):
        type(self).odom_on = False
        rospy.sleep(0.7)                     # odom_timeout_s = 0.5
        type(self).velocity = (0.2, 0.0)     # the robot drives +x (yaw 0) at the commanded speed
        t_start = rospy.Time.now().to_sec()
        rate = rospy.Rate(20)
        while rospy.Time.now().to_sec() < t_start + 3.0:
            cmd = Twist()
            cmd.linear.x = 0.2
            self.pub_cmd.publish(cmd)
            rate.sleep()
        est = self.latest_estimate()
        self.assertAlmostEqual(est[3], 0.2, delta=0.03, msg='v_long from /cmd_vel')
        self.assertAlmostEqual(est[1], self.position[0], delta=0.04)
        status = self.latest_status(rospy.Time.now().to_sec())
        values = {kv.key: kv.value for kv in status.values}
        self.assertEqual(values['twist_source'], 'cmd_vel')
        self.assertEqual(status.level, 0, status.message)


if __name__ == '__main__':
    rostest.rosrun('marvelmind_bridge', 'bridge_input', BridgeInputTest)
