#!/usr/bin/env python3
"""rostest: base_node turns twists into the right wheel speeds, stops on timeout and on NaN."""
import math
import threading
import time
import unittest

import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Log
from sensor_msgs.msg import JointState

NAMES = ['front_left_wheel', 'front_right_wheel', 'rear_left_wheel', 'rear_right_wheel']
PERIOD_S = 0.02
TIMEOUT_S = 0.25
# Delivery latency allowance on top of one period (two local hops through rospy).
LATENCY_S = 0.03


def twist(vx, vy, wz):
    msg = Twist()
    msg.linear.x, msg.linear.y, msg.angular.z = vx, vy, wz
    return msg


class BaseNodeTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node('base_node_rostest')
        cls.lock = threading.Lock()
        cls.wheel_cmds = []   # (receive wall time, JointState)
        cls.logs = []
        cls.pub = rospy.Publisher('/cmd_vel', Twist, queue_size=10)
        rospy.Subscriber('/wheel_cmd', JointState, cls.on_wheel_cmd)
        rospy.Subscriber('/rosout', Log, cls.on_log)
        cls.odoms = []
        cls.diag = None
        cls.states_pub = rospy.Publisher('/wheel_states', JointState, queue_size=10)
        rospy.Subscriber('/odom', Odometry, lambda m: cls.odoms.append(m))
        rospy.Subscriber('/diagnostics', DiagnosticArray, lambda m: setattr(cls, 'diag', m))
        deadline = time.time() + 15.0
        while time.time() < deadline and (not cls.wheel_cmds or cls.pub.get_num_connections() == 0):
            time.sleep(0.05)

    @classmethod
    def on_wheel_cmd(cls, msg):
        with cls.lock:
            cls.wheel_cmds.append((time.time(), msg))

    @classmethod
    def on_log(cls, msg):
        if msg.name == '/base_node':
            with cls.lock:
                cls.logs.append(msg)

    def messages_since(self, t0):
        with self.lock:
            return [(t, m) for t, m in self.wheel_cmds if t >= t0]

    def stream(self, msg, duration_s, rate_hz=20.0):
        end = time.time() + duration_s
        while time.time() < end:
            self.pub.publish(msg)
            time.sleep(1.0 / rate_hz)
        return time.time()

    def settle_to_zero(self):
        self.pub.publish(twist(0.0, 0.0, 0.0))
        time.sleep(0.1)

    def assert_wheels(self, msg, expected, tol=1e-9):
        self.assertEqual(list(msg.name), NAMES)
        for got, want in zip(msg.velocity, expected):
            self.assertAlmostEqual(got, want, delta=tol)

    def test_a_twist_gives_hand_computed_wheel_speeds(self):
        self.assertTrue(self.wheel_cmds, 'no /wheel_cmd at all')
        # r = 0.05, k = 0.1 + 0.15 = 0.25: vx=0.1, vy=0.2, w=0.5
        t0 = self.stream(twist(0.1, 0.2, 0.5), 0.3)
        msg = self.messages_since(t0 - 0.05)[-1][1]
        self.assert_wheels(msg, [-4.5, 8.5, 3.5, 0.5])
        self.settle_to_zero()

    def test_b_saturation_scales_all_wheels_to_the_limit(self):
        # Fastest wheel FR = (0.4 + 0.3 + 0.25) / 0.05 = 19 rad/s > 10: all times 10/19.
        t0 = self.stream(twist(0.4, 0.3, 1.0), 0.3)
        msg = self.messages_since(t0 - 0.05)[-1][1]
        self.assert_wheels(msg, [-30.0 / 19, 10.0, 90.0 / 19, 70.0 / 19])
        self.settle_to_zero()

    def test_c_watchdog_zeroes_within_one_period_after_timeout(self):
        t_last = self.stream(twist(0.2, 0.0, 0.0), 0.5, rate_hz=50.0)
        self.pub.publish(twist(0.2, 0.0, 0.0))
        t_last = time.time()
        time.sleep(TIMEOUT_S + 0.3)
        msgs = self.messages_since(t_last - 0.1)
        # Stamps are base_node's tick times (wall time here): the return trip does not count.
        first_zero = next(m.header.stamp.to_sec() for t, m in msgs
                          if all(v == 0.0 for v in m.velocity))
        last_moving = max(m.header.stamp.to_sec() for t, m in msgs
                          if any(v != 0.0 for v in m.velocity))
        # Not before the timeout, and no later than one period after it.
        self.assertGreater(last_moving, t_last + TIMEOUT_S - PERIOD_S - LATENCY_S)
        self.assertLess(first_zero, t_last + TIMEOUT_S + PERIOD_S + LATENCY_S)
        self.assertTrue(all(all(v == 0.0 for v in m.velocity) for t, m in msgs
                            if m.header.stamp.to_sec() > first_zero))
        with self.lock:
            errors = [l.msg for l in self.logs if l.level == Log.ERROR]
        self.assertIn("Haven't received /cmd_vel for 0.25 s. Stopping robot until it continues.",
                      errors)
        # Commands return -> the robot moves again.
        t0 = self.stream(twist(0.2, 0.0, 0.0), 0.2)
        self.assert_wheels(self.messages_since(t0 - 0.05)[-1][1], [4.0] * 4)
        self.settle_to_zero()

    def test_d_nan_and_inf_twists_never_reach_wheel_cmd(self):
        t_start = time.time()
        self.stream(twist(0.1, 0.0, 0.0), 0.2)
        t_bad = time.time()
        for bad in (twist(float('nan'), 0.0, 0.0), twist(0.1, float('inf'), 0.0),
                    twist(0.1, 0.0, float('-inf')),
                    twist(float('nan'), float('nan'), float('nan'))):
            self.stream(bad, 0.1, rate_hz=50.0)
        time.sleep(0.05)
        msgs = self.messages_since(t_start)
        self.assertTrue(all(math.isfinite(v) for _, m in msgs for v in m.velocity))
        after = [m for t, m in msgs if t > t_bad + PERIOD_S + LATENCY_S]
        self.assertTrue(after)
        self.assertTrue(all(v == 0.0 for m in after for v in m.velocity),
                        'wheels kept moving after a non-finite /cmd_vel')
        with self.lock:
            warnings = [l.msg for l in self.logs if l.level == Log.WARN]
        self.assertTrue(any('non-finite' in w for w in warnings))
        t0 = self.stream(twist(0.1, 0.0, 0.0), 0.2)
        self.assert_wheels(self.messages_since(t0 - 0.05)[-1][1], [2.0] * 4)
        self.settle_to_zero()


    def test_e_wheel_states_integrate_to_odom_and_bad_feedback_is_rejected(self):
        deadline = time.time() + 5.0
        while self.states_pub.get_num_connections() == 0 and time.time() < deadline:
            time.sleep(0.05)
        # Forward 0.1 m/s: every wheel 2 rad/s (r = 0.05). Stamped 0.02 s apart, 51 messages = 1 s.
        t0 = rospy.Time.now()
        start = len(self.odoms)
        for i in range(51):
            msg = JointState(name=list(reversed(NAMES)), velocity=[2.0] * 4)
            msg.header.stamp = t0 + rospy.Duration(0.02 * i)
            self.states_pub.publish(msg)
            time.sleep(0.005)
        bad = [JointState(name=NAMES, velocity=[2.0, float('nan'), 2.0, 2.0]),
               JointState(name=NAMES[:3], velocity=[2.0] * 3),
               JointState(name=NAMES, velocity=[2.0] * 3)]
        for msg in bad:
            msg.header.stamp = t0 + rospy.Duration(1.1)
            self.states_pub.publish(msg)
        time.sleep(0.3)
        odoms = self.odoms[start:]
        self.assertEqual(len(odoms), 51, 'every valid /wheel_states gives one /odom, bad ones none')
        first, last = odoms[0].pose.pose.position, odoms[-1].pose.pose.position
        self.assertAlmostEqual(last.x - first.x, 0.1, delta=1e-9)
        self.assertAlmostEqual(last.y - first.y, 0.0, delta=1e-9)
        self.assertAlmostEqual(odoms[-1].twist.twist.linear.x, 0.1, delta=1e-9)
        self.assertEqual(odoms[-1].header.frame_id, 'odom')
        self.assertEqual(odoms[-1].child_frame_id, 'base_link')
        self.assertGreater(odoms[-1].pose.covariance[0], odoms[0].pose.covariance[0])
        time.sleep(1.1)
        values = {kv.key: kv.value for kv in self.diag.status[0].values}
        self.assertEqual(values['rejected_wheel_states'], '3')
        self.assertGreaterEqual(int(values['rejected_cmd_vel']), 4)


if __name__ == '__main__':
    rostest.rosrun('mecanum_base', 'base_node_rostest', BaseNodeTest)
