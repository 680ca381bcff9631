#!/usr/bin/env python3
"""rostest node for the localisation fault tests (test/stale_localisation.test,
test/malformed_hedge.test). It sits between the simulated Marvelmind driver (/hedge_pos_ang) and
the navigation nodes (which read /gated/hedge_pos_ang), relays the fixes, and

* ``~mode: stale``: stops relaying while the robot drives and asserts that the wheels stop within
  ``~max_stop_delay_s`` of the last fix (simulated time) and that no non-zero /wheel_cmd follows;
* ``~mode: malformed``: also injects malformed hedge_pos_ang (flags bit 0 set, NaN, inf, jumps)
  for the robot's address and asserts that the estimate stays with the ground truth, that every
  node of the graph stays alive and that the mission still succeeds.
"""
import json
import math
import random
import threading
import time
import unittest

import rosnode
import rospy
import rostest
from marvelmind_nav.msg import hedge_pos_ang
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import String, Time

from mecanum_common.ros.testing import wall_wait

NODES = ('/sim_obstacles', '/sim_base', '/sim_hedgehogs', '/hedge_bridge', '/base_node',
         '/obstacle_tracker', '/mpc_dcbf', '/mission_monitor')


class LocalisationFaults(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node('localisation_faults')
        cls.lock = threading.Lock()
        cls.relay = True
        cls.last_relayed = None
        cls.mission_start = None
        cls.wheel_cmds = []       # (sim time, max |velocity|)
        cls.truth = None
        cls.estimate_errors = []  # (sim time, |estimate - truth|)
        cls.result = None
        cls.robot_address = rospy.get_param('~robot_address', 5)
        cls.last_device_ms = 0    # device timestamp of the robot's last real fix
        cls.pub = rospy.Publisher('/gated/hedge_pos_ang', hedge_pos_ang, queue_size=50)
        rospy.Subscriber('/hedge_pos_ang', hedge_pos_ang, cls.on_fix, queue_size=50)
        rospy.Subscriber('/mission/start', Time, cls.on_start)
        rospy.Subscriber('/wheel_cmd', JointState, cls.on_wheel_cmd, queue_size=100)
        rospy.Subscriber('/sim/ground_truth', Odometry, cls.on_truth, queue_size=5)
        rospy.Subscriber('/robot/odometry', Odometry, cls.on_estimate, queue_size=20)
        rospy.Subscriber('/mission_monitor/result', String, cls.on_result)

    @classmethod
    def on_fix(cls, msg):
        with cls.lock:
            if not cls.relay:
                return
            cls.last_relayed = rospy.Time.now().to_sec()
            if msg.address == cls.robot_address:
                cls.last_device_ms = msg.timestamp_ms
        cls.pub.publish(msg)

    @classmethod
    def on_start(cls, msg):
        cls.mission_start = msg.data.to_sec()

    @classmethod
    def on_wheel_cmd(cls, msg):
        speed = max((abs(v) for v in msg.velocity), default=0.0)
        with cls.lock:
            cls.wheel_cmds.append((rospy.Time.now().to_sec(), speed))

    @classmethod
    def on_truth(cls, msg):
        cls.truth = (msg.pose.pose.position.x, msg.pose.pose.position.y)

    @classmethod
    def on_estimate(cls, msg):
        if cls.truth is None:
            return
        p = msg.pose.pose.position
        error = math.hypot(p.x - cls.truth[0], p.y - cls.truth[1])
        with cls.lock:
            cls.estimate_errors.append((rospy.Time.now().to_sec(), error))

    @classmethod
    def on_result(cls, msg):
        cls.result = json.loads(msg.data)

    def mission_time(self):
        if self.mission_start is None:
            return -1.0
        return rospy.Time.now().to_sec() - self.mission_start

    def wait_until_driving(self, mission_time_s):
        self.assertTrue(wall_wait(lambda: self.mission_time() >= mission_time_s, 120),
                        'mission did not start / reach t = %.1f s' % mission_time_s)

        def driving():
            with self.lock:
                return any(s > 0.1 for _, s in self.wheel_cmds[-5:])
        # a loaded machine may pause the robot briefly (stale input): wait for motion
        self.assertTrue(wall_wait(driving, 20), 'robot not driving at t = %.1f s'
                        % self.mission_time())

    def test_stale_or_malformed(self):
        mode = rospy.get_param('~mode')
        if mode == 'stale':
            self.check_stale()
        elif mode == 'malformed':
            self.check_malformed()
        else:
            self.fail('~mode must be stale or malformed, got %r' % mode)

    def check_stale(self):
        self.wait_until_driving(3.0)
        with self.lock:
            type(self).relay = False
        rospy.sleep(0.3)   # simulated time: let the last relayed message settle
        with self.lock:
            last_fix = self.last_relayed
        self.assertTrue(wall_wait(lambda: rospy.Time.now().to_sec() > last_fix + 2.5, 60))
        with self.lock:
            after = [(t, s) for t, s in self.wheel_cmds if t > last_fix]
        self.assertTrue(after, 'no /wheel_cmd after the fixes stopped')
        nonzero = [t for t, s in after if s > 1e-9]
        stop_delay = (max(nonzero) - last_fix) if nonzero else 0.0
        max_delay = rospy.get_param('~max_stop_delay_s', 0.5)
        rospy.loginfo('localisation_faults: last non-zero /wheel_cmd %.3f s after the last fix',
                      stop_delay)
        self.assertLessEqual(stop_delay, max_delay,
                             'wheels still commanded %.3f s after the last hedgehog fix (limit '
                             '%.2f s)' % (stop_delay, max_delay))
        # and they stay stopped: zero commands keep coming for the rest of the window
        zeros_after = [t for t, s in after if s <= 1e-9 and t > last_fix + max_delay]
        self.assertGreater(len(zeros_after), 20, 'base_node stopped publishing /wheel_cmd')
        # fixes return: the robot drives again
        with self.lock:
            type(self).relay = True
            count = len(self.wheel_cmds)
        self.assertTrue(wall_wait(lambda: any(s > 0.1 for _, s in self.wheel_cmds[count:]), 30),
                        'robot did not resume after the fixes returned')

    def check_malformed(self):
        self.wait_until_driving(2.0)
        rng = random.Random(7)
        truth = self.truth
        injected = 0
        t_end = rospy.Time.now().to_sec() + rospy.get_param('~inject_s', 4.0)
        rate = rospy.Rate(30)
        injection_start = rospy.Time.now().to_sec()
        while rospy.Time.now().to_sec() < t_end and not rospy.is_shutdown():
            truth = self.truth
            kind = injected % 5
            msg = hedge_pos_ang(address=self.robot_address, timestamp_ms=0, z_m=0.25,
                                flags=0x02, angle=0.0)
            msg.x_m, msg.y_m = truth
            if kind == 0:       # coordinates unavailable, wild values
                msg.flags, msg.x_m, msg.y_m = 0x03, 9.0, -9.0
            elif kind == 1:
                msg.x_m = float('nan')
            elif kind == 2:
                msg.y_m = float('inf')
            else:               # isolated jumps of 0.5 .. 1.5 m in random directions
                angle = rng.uniform(0, 2 * math.pi)
                jump = rng.uniform(0.5, 1.5)
                msg.x_m += jump * math.cos(angle)
                msg.y_m += jump * math.sin(angle)
            # plausible device time (just after the last real fix): the content is what is bad
            with self.lock:
                msg.timestamp_ms = self.last_device_ms + 1
            self.pub.publish(msg)
            injected += 1
            rate.sleep()
        rospy.sleep(1.0)
        with self.lock:
            during = [e for t, e in self.estimate_errors if t >= injection_start]
        self.assertGreater(len(during), 50, 'too few /robot/odometry messages during injection')
        limit = rospy.get_param('~max_estimate_error_m', 0.15)
        self.assertLess(max(during), limit, 'estimate moved %.3f m from ground truth under '
                        'malformed input (limit %.2f m)' % (max(during), limit))
        for node in NODES:
            self.assertTrue(rosnode.rosnode_ping(node, max_count=1), '%s died' % node)
        self.assertTrue(wall_wait(lambda: self.result is not None, 150), 'no mission result')
        self.assertTrue(self.result['success'], self.result)
        for node in NODES:
            self.assertTrue(rosnode.rosnode_ping(node, max_count=1), '%s died' % node)


if __name__ == '__main__':
    rostest.rosrun('mecanum_nav', 'localisation_faults', LocalisationFaults)
