#!/usr/bin/env python3
"""rostest node for the fleet integration tests (test/fleet_*.test): waits for mission_monitor's
fleet verdict and asserts every robot arrived, no robot-robot contact, no collision with an
obstacle, robot-robot clearance > 0 (ground truth). Parameter (private): wall_timeout_s (float,
300)."""
import json
import time
import unittest

import rospy
import rostest
from std_msgs.msg import String


class FleetCheck(unittest.TestCase):
    result = None

    @classmethod
    def setUpClass(cls):
        rospy.init_node('fleet_check')
        rospy.Subscriber('/mission_monitor/result', String, cls.on_result)
        end = time.monotonic() + rospy.get_param('~wall_timeout_s', 300.0)
        while time.monotonic() < end and not rospy.is_shutdown() and cls.result is None:
            time.sleep(0.2)

    @classmethod
    def on_result(cls, msg):
        cls.result = json.loads(msg.data)

    def verdict(self):
        self.assertIsNotNone(self.result, 'mission_monitor gave no result')
        self.assertIn('robots', self.result, 'not a fleet verdict: %r' % self.result)
        return self.result

    def test_1_every_robot_arrives(self):
        result = self.verdict()
        self.assertTrue(result['all_reached'], result)
        self.assertIsNotNone(result['makespan_s'], result)
        for name, robot in result['robots'].items():
            self.assertEqual(robot['outcome'], 'reached', (name, robot))

    def test_2_no_robot_robot_contact(self):
        result = self.verdict()
        self.assertEqual(result['robot_robot_collisions'], 0, result)
        self.assertGreater(result['min_robot_robot_clearance_m'], 0.0, result)

    def test_3_no_collision(self):
        result = self.verdict()
        for name, robot in result['robots'].items():
            self.assertFalse(robot['collision'], (name, robot))
        self.assertTrue(result['success'], result['reasons'])


if __name__ == '__main__':
    rostest.rosrun('mecanum_nav', 'fleet_check', FleetCheck)
