#!/usr/bin/env python3
"""rostest node for the fleet integration tests (test/fleet_*.test): waits for mission_monitor's
fleet verdict and asserts every robot arrived, no robot-robot contact, no collision with an
obstacle, robot-robot clearance > 0 (ground truth); with ~plan_robots also that the robots
shared their plans (shared avoidance): every robot's mpc_dcbf published its plan on
/fleet/plan_<address> and every other robot's mpc_dcbf subscribes to it. Parameters (private):
wall_timeout_s (float, 300), plan_robots (list of [address, robot namespace], default none)."""
import json
import time
import unittest

import rosgraph
import rospy
import rostest
from std_msgs.msg import String

from mecanum_nav.msg import FleetPlan


class FleetCheck(unittest.TestCase):
    result = None
    plans = {}          # address -> (count, the last FleetPlan)

    @classmethod
    def setUpClass(cls):
        rospy.init_node('fleet_check')
        rospy.Subscriber('/mission_monitor/result', String, cls.on_result)
        cls.plan_robots = {int(a): str(n) for a, n in rospy.get_param('~plan_robots', [])}
        for address in cls.plan_robots:
            rospy.Subscriber('/fleet/plan_%d' % address, FleetPlan, cls.on_plan,
                             callback_args=address)
        end = time.monotonic() + rospy.get_param('~wall_timeout_s', 300.0)
        while time.monotonic() < end and not rospy.is_shutdown() and cls.result is None:
            time.sleep(0.2)

    @classmethod
    def on_result(cls, msg):
        if cls.result is None:   # the subscribers of the plans, while the graph still runs
            cls.subscribers = {topic: nodes for topic, nodes in
                               rosgraph.Master('/fleet_check').getSystemState()[1]}
        cls.result = json.loads(msg.data)

    @classmethod
    def on_plan(cls, msg, address):
        count, _ = cls.plans.get(address, (0, None))
        cls.plans[address] = (count + 1, msg)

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


    def test_4_the_robots_shared_their_plans(self):
        if not self.plan_robots:
            self.skipTest('no ~plan_robots')
        self.verdict()
        for address, name in self.plan_robots.items():
            topic = '/fleet/plan_%d' % address
            count, last = self.plans.get(address, (0, None))
            # a plan per control period (10 Hz) over a mission of several seconds
            self.assertGreater(count, 20, (topic, count))
            self.assertEqual(last.address, address)
            self.assertEqual(last.header.frame_id, 'map')
            self.assertGreater(last.radius, 0.0)
            self.assertEqual(len(last.positions), 21)   # N + 1 of the paper's horizon
            readers = set(self.subscribers.get(topic, []))
            for other in self.plan_robots.values():
                if other != name:
                    self.assertIn('/%s/mpc_dcbf' % other, readers, (topic, readers))


if __name__ == '__main__':
    rostest.rosrun('mecanum_nav', 'fleet_check', FleetCheck)
