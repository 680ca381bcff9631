#!/usr/bin/env python3
"""rostest: the mecanum_nav nodes exit at start-up (code 2) on a bad parameter, naming the
parameter, the value and the accepted range."""
import subprocess
import unittest

import rospy
import rostest

CASES = [
    ('obstacle_tracker', ['_track_timeout_s:=-1.0'],
     '/track_timeout_s = -1.0 is invalid: accepted a finite number in (0, inf) s'),
    ('obstacle_tracker', ['_obstacle_addresses:=[11, 300]'],
     '/obstacle_addresses = [11, 300] is invalid: accepted'),
    ('obstacle_tracker', ['_static_obstacles:=[{x: 1.0, y: 0.5, radius: 0}]'],
     'static_obstacles[0].radius'),
    ('mpc_dcbf_node', ['_odometry_timeout_s:=0.0'], 'odometry_timeout_s = 0.0'),
    ('mpc_dcbf_node', ['_controller_overrides:={gamma: 5.0}'], 'gamma'),
    ('mpc_dcbf_node', ['_scenario:=no_such_scenario'], 'no_such_scenario'),
    ('mpc_dcbf_node', ['_controller_config:=/nonexistent/controller.yaml'], 'cannot read'),
    ('sim_obstacles', ['_scenario:=no_such_scenario'], 'no_such_scenario'),
    ('mission_monitor', ['_scenario:=setpoint_free', '_settle_s:=-1.0'], 'settle_s = -1.0'),
]


class NodeParameters(unittest.TestCase):
    def test_bad_parameters_stop_the_node_with_a_clear_message(self):
        rospy.init_node('node_parameters', anonymous=True)
        for index, (node, args, expected) in enumerate(CASES):
            name = '__name:=bad_%s_%d' % (node, index)
            proc = subprocess.run(['rosrun', 'mecanum_nav', node, name] + args,
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=60,
                                  universal_newlines=True)
            self.assertEqual(proc.returncode, 2, '%s %s: exit code %d\n%s' % (
                node, args, proc.returncode, proc.stdout[-2000:]))
            self.assertIn(expected, proc.stdout, '%s %s:\n%s' % (node, args, proc.stdout))


if __name__ == '__main__':
    rostest.rosrun('mecanum_nav', 'node_parameters_check', NodeParameters)
